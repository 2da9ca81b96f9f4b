//! README's column table is the run schema's, word for word: the table
//! between `<!-- schema:begin -->` and `<!-- schema:end -->` must equal
//! `gauntlet campaign schema` (the schema's Markdown).

#[test]
fn readme_column_table_is_the_run_schema() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let (_, rest) = readme
        .split_once("<!-- schema:begin -->\n")
        .expect("README has a <!-- schema:begin --> line");
    let (table, _) = rest
        .split_once("<!-- schema:end -->")
        .expect("README has a <!-- schema:end --> line");
    let want = gauntlet_engine::campaign::schema::markdown_table();
    assert!(
        table == want,
        "README's column table differs from the run schema; replace it with the output of \
         `gauntlet campaign schema`:\n{want}"
    );
}
