//! The whole xpdcs command line, with one more law: `pid-gravity`.

fn main() -> std::process::ExitCode {
    xpdcs::App::new()
        .law("pid-gravity", pid_gravity::PidGravity::from_config)
        .run()
}
