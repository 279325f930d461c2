//! The `cayley` command-line tool.
fn main() {
    println!("cayley: work in progress");
}
