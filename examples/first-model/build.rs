fn main() {
    // Writes OUT_DIR/pendulum.rs (only when its content changes) and the rerun-if-changed lines.
    let job = cayley_codegen::builder::Builder::new().model("pendulum.toml");
    if let Err(e) = job.generate() {
        eprintln!("cayley: {e}");
        std::process::exit(1);
    }
}
