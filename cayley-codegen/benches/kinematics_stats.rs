//! Prints, for N = 2..10, the op counts of every generated kinematics function and the time to
//! build and render them (`cargo bench -p cayley-codegen --bench kinematics_stats`).

use cayley_codegen::builder::Builder;
use std::time::Instant;

fn main() {
    println!("| N | function | instructions | add | mul | div | flops |");
    println!("|---|---|---|---|---|---|---|");
    let mut times = Vec::new();
    for n in 2..=10 {
        let t = Instant::now();
        if let Err(e) =
            cayley_codegen::kinematics::functions(n, &cayley_codegen::kinematics::Item::ALL)
        {
            eprintln!("N = {n}: {e}");
            std::process::exit(1);
        }
        let t_sym = t.elapsed();
        let t = Instant::now();
        let report = match Builder::new().kinematics(n).render() {
            Ok(r) => r,
            Err(e) => {
                eprintln!("N = {n}: {e}");
                std::process::exit(1);
            }
        };
        let dt = t.elapsed();
        let bytes: usize = report.files.iter().map(|f| f.content.len()).sum();
        times.push((n, t_sym, dt, bytes));
        for f in &report.functions {
            println!(
                "| {n} | {} | {} | {} | {} | {} | {} |",
                f.name,
                f.instrs.unwrap_or_default(),
                f.ops.add,
                f.ops.mul,
                f.ops.div,
                f.ops.flops()
            );
        }
    }
    // Where the N = 10 render spends its time.
    let fns = cayley_codegen::kinematics::functions(10, &cayley_codegen::kinematics::Item::ALL)
        .unwrap_or_default();
    let t = Instant::now();
    let mut bytes = 0;
    for f in &fns {
        if let Ok(text) =
            cayley_codegen::emit::rust::emit_function(&f.program, &f.spec, &Default::default())
        {
            bytes += text.len();
        }
    }
    eprintln!(
        "N = 10: printing {:.0} ms ({bytes} bytes)",
        t.elapsed().as_secs_f64() * 1e3
    );
    println!();
    println!("| N | symbolic + program | complete render (incl. symbolic) | Rust bytes |");
    println!("|---|---|---|---|");
    for (n, ts, dt, bytes) in times {
        println!(
            "| {n} | {:.1} ms | {:.1} ms | {bytes} |",
            ts.as_secs_f64() * 1e3,
            dt.as_secs_f64() * 1e3
        );
    }
}
