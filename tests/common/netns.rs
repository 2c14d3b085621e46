//! Running tests/ros/harness.py in a private network namespace (tests/ros/run_in_netns.sh), with a
//! timeout that kills the whole process group (harness, node, player) and the output shown.
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Run `harness.py --geoflat BIN --repo REPO ARGS...` with Python `py`; panics with the whole output
/// (and the FAIL lines first) on failure or after `timeout`; returns stdout on success. `what`
/// names the run in messages.
pub fn run_harness(py: &str, args: &[&str], timeout: Duration, what: &str) -> String {
    run_script(py, "tests/ros/harness.py", args, &[], timeout, what)
}

/// [`run_harness`] for any scenario script of tests/ros (harness.py, test_rclpy.py), with extra
/// environment variables `envs`.
pub fn run_script(py: &str, script: &str, args: &[&str], envs: &[(&str, String)], timeout: Duration, what: &str) -> String {
    let repo = env!("CARGO_MANIFEST_DIR");
    let mut all: Vec<&str> = vec!["tests/ros/run_in_netns.sh", py, script, "--geoflat", env!("CARGO_BIN_EXE_geoflat"), "--repo", repo];
    all.extend_from_slice(args);
    let mut child = Command::new("bash")
        .args(&all)
        .envs(envs.iter().map(|(k, v)| (*k, v.as_str())))
        .current_dir(repo)
        // always a namespace of its own, even if cargo itself runs inside one
        .env_remove("GEOFLAT_IN_NETNS")
        .env("PYTHONUNBUFFERED", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start bash tests/ros/run_in_netns.sh: {e}"));
    let pgid = child.id();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out_t = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_t = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break Some(st);
        }
        if t0.elapsed() > timeout {
            // the harness and everything it started: the whole process group
            let _ = Command::new("kill").args(["-KILL", "--", &format!("-{pgid}")]).status();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let stdout = out_t.join().unwrap();
    let stderr = err_t.join().unwrap();
    let elapsed = t0.elapsed().as_secs_f64();
    println!("{stdout}");
    if !stderr.trim().is_empty() {
        println!("--- stderr ---\n{stderr}");
    }
    match status {
        None => panic!("{what}: no result after {} s (killed)\n{stdout}\n{stderr}", timeout.as_secs()),
        Some(st) if !st.success() => {
            let fails: Vec<&str> = stdout.lines().filter(|l| l.starts_with("FAIL")).collect();
            panic!("{what} failed ({st}, {elapsed:.1} s):\n{}\n\nfull output:\n{stdout}\n{stderr}", fails.join("\n"))
        }
        Some(_) => println!("{what}: passed in {elapsed:.1} s"),
    }
    stdout
}
