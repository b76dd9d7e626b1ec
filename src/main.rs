use clap::Parser;

fn main() {
    let cli = facl::cli::Cli::parse();
    if let Err(error) = facl::cli::dispatch(cli) {
        eprintln!("error: {error}");
        std::process::exit(error.exit_code());
    }
}
