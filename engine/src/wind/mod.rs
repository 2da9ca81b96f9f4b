//! placeholder until the wind helper lands
