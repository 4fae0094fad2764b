//! `cbba-agent --config FILE --id N (--keys DIR | --insecure) [--out DIR]
//! [--netem SPEC] [--listen EP] [--connect EP]... [--timeout S]
//! [--split-after S] [--linger S]`
//!
//! `cbba-agent keys --config FILE --out DIR`: writes the mission's keys.
//!
//! Exit codes: 0 done (or split), 1 environment failure (zenoh, files),
//! 2 bad arguments or config (also found at run time: its peers run
//! another mission or scenario, or an older process has its id), 3
//! timeout, 130 interrupted.

use agent::{AgentStatus, Args, KeysArgs};
use clap::Parser;
use std::process::ExitCode;
use tracing_subscriber::EnvFilter;

fn main() -> ExitCode {
    // A subcommand by its first word, so the agent's own flags stay flat.
    if std::env::args_os().nth(1).is_some_and(|a| a == "keys") {
        return keys(KeysArgs::parse_from(std::env::args_os().skip(1)));
    }
    let args = Args::parse();
    let config = match args.into_config() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("cbba-agent: {e}");
            return ExitCode::from(2);
        }
    };
    if let Err(e) = std::fs::create_dir_all(&config.out) {
        eprintln!("cbba-agent: {}: {e}", config.out.display());
        return ExitCode::from(1);
    }
    let appender =
        tracing_appender::rolling::never(&config.out, format!("agent-{}.log", config.id));
    let (writer, guard) = tracing_appender::non_blocking(appender);
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(writer)
        .with_ansi(false)
        .init();

    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("cbba-agent: cannot start the tokio runtime: {e}");
            return ExitCode::from(1);
        }
    };
    let id = config.id;
    let timeout = config.timeout;
    // No hard-stop thread: planning runs on its own thread, so the loop
    // honours --timeout and signals at once, mid-solve.
    // Install the handlers before anything slow, so an early SIGINT/SIGTERM
    // is a graceful stop at the first poll, not the default kill.
    let outcome = runtime.block_on(async {
        let shutdown = shutdown_signal()?;
        agent::run(config, shutdown).await
    });
    let code: u8 = match outcome {
        Ok(r) => match r.status {
            AgentStatus::Done | AgentStatus::Split => 0,
            AgentStatus::Timeout => {
                eprintln!(
                    "cbba-agent {id}: no agreement within --timeout {:.1} s (state written)",
                    timeout.as_secs_f64()
                );
                3
            }
            AgentStatus::Interrupted => {
                eprintln!("cbba-agent {id}: interrupted");
                130
            }
            AgentStatus::DuplicateId | AgentStatus::WrongMission => {
                let why = r.duplicate_id.iter().chain(&r.config_mismatch).next();
                eprintln!(
                    "cbba-agent {id}: {}",
                    why.map_or("misconfigured", String::as_str)
                );
                2
            }
        },
        Err(e) => {
            tracing::error!("{e}");
            eprintln!("cbba-agent {id}: {e}");
            if e.is_usage() {
                2
            } else {
                1
            }
        }
    };
    // The result is written and the session closed: exit now, without
    // waiting for the runtime's or the planner thread's leftovers (a leg
    // solve may still be running there). Flush the log first.
    drop(guard);
    std::process::exit(code.into())
}

/// Registers SIGINT and SIGTERM now; the future resolves on either.
fn shutdown_signal() -> agent::Result<impl std::future::Future<Output = ()>> {
    let io = |source| agent::AgentError::Io {
        path: "signal handler".into(),
        source,
    };
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut int = signal(SignalKind::interrupt()).map_err(io)?;
        let mut term = signal(SignalKind::terminate()).map_err(io)?;
        Ok(async move {
            tokio::select! {
                _ = int.recv() => {}
                _ = term.recv() => {}
            }
        })
    }
    #[cfg(not(unix))]
    {
        let _ = io;
        Ok(async {
            let _ = tokio::signal::ctrl_c().await;
        })
    }
}

/// `cbba-agent keys`: exit 0 with the files listed, or 2 with one line.
fn keys(args: KeysArgs) -> ExitCode {
    match args.run() {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("cbba-agent keys: {e}");
            ExitCode::from(2)
        }
    }
}
