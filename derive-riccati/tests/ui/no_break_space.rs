derive_riccati::arm! {
    name: cyl,
}

fn main() {}
