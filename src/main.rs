//! `xpdcs`: the command line with the paper's three laws.

fn main() -> std::process::ExitCode {
    xpdcs::App::new().run()
}
