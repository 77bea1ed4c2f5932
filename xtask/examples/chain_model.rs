//! Prints the generic spatial n-joint chain of the scale benchmark: `cargo run -p xtask --example chain_model -- 10 > chain10.rs`.

fn main() {
    let n: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    print!("{}", xtask::bench::spatial_chain_model(n));
}
