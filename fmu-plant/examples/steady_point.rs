//! Prints the steady state at the nominal point (or at the Av, N given as arguments) and the
//! open-loop poles of the plant linearised there (eigenvalues of the Jacobian of
//! dx/dt = Z(x)^-1 f(x, u), as time constants; one is zero: the charge is an invariant).
use fmu_plant::params::{Inputs, Params};
use fmu_plant::plant::{Plant, open_loop_poles};

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let mut u = Inputs::nominal();
    if args.len() >= 2 {
        u.av = args[0];
        u.n = args[1];
    }
    let mut plant = Plant::new(Params::nominal(), u);
    if let Err(e) = plant.initialize() {
        eprintln!("{e}");
        std::process::exit(1);
    }
    let o = plant.outputs().expect("outputs at the steady state");
    println!("{o:#?}");
    println!("state {:?}", plant.x);
    match open_loop_poles(&plant) {
        Ok(poles) => {
            println!("open-loop poles at Av = {} %, N = {} Hz", u.av, u.n);
            for (re, im) in poles {
                if re.abs() < 1e-9 {
                    println!("  {re:+.3e} 1/s  (the charge invariant)");
                } else {
                    println!("  tau {:9.3} s   ({re:+.5} {im:+.5}i 1/s)", -1.0 / re);
                }
            }
        }
        Err(e) => eprintln!("poles: {e}"),
    }
}
