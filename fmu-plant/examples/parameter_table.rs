//! Prints the plant's parameter table (value, unit, source or reason) as the HTML block of its
//! documentation page, `docs/fmu/RefrigerationPlant/overview.html`; a test keeps the two equal.
fn main() {
    println!("{}", fmu_plant::params::Params::nominal().table_html());
}
