//! The acceptance suites live in the test targets `suite/physics` (issue #2) and `suite/control` (issue #3); this library is empty.
