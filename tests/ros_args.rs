//! ROS 2 `--ros-args` parsing: splitting, remaps, name resolution, parameters and params files.

use geoflat::ros::args::*;
use std::path::PathBuf;

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn parse(v: &[&str]) -> Result<RosArgs, ArgsError> {
    parse_ros_args(&strings(v))
}

fn parse_ok(v: &[&str]) -> RosArgs {
    parse(v).unwrap_or_else(|e| panic!("{v:?}: {e}"))
}

fn parse_err(v: &[&str]) -> ArgsError {
    match parse(v) {
        Ok(a) => panic!("{v:?} parsed to {a:?}"),
        Err(e) => e,
    }
}

/// Writes a params file under the test target's scratch directory.
fn params_file(name: &str, text: &str) -> String {
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("ros_args_{name}.yaml"));
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// The single `-p` value of `NAME:=VALUE`.
fn p(rule: &str) -> ParamValue {
    let args = parse_ok(&["-p", rule]);
    assert_eq!(args.params.len(), 1, "{rule}");
    args.params[0].2.clone()
}

fn param_err(rule: &str) -> String {
    match parse_err(&["-p", rule]) {
        e @ ArgsError::InvalidParam { .. } => e.to_string(),
        e => panic!("{rule}: unexpected error {e:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Splitting

#[test]
fn split_sections_and_terminators() {
    let argv = strings(&["plan", "--ros-args", "-r", "__node:=a", "--", "--out", "x.json", "--ros-args", "-p", "k:=1"]);
    let (app, ros) = split_args(&argv);
    assert_eq!(app, strings(&["plan", "--out", "x.json"]));
    assert_eq!(ros, strings(&["-r", "__node:=a", "-p", "k:=1"]));

    // A `--` outside a section is an application argument; one inside closes the section only.
    let (app, ros) = split_args(&strings(&["--", "a", "--ros-args", "-e", "x", "--", "--", "b"]));
    assert_eq!(app, strings(&["--", "a", "--", "b"]));
    assert_eq!(ros, strings(&["-e", "x"]));

    // Back-to-back sections, and no section at all.
    let (app, ros) = split_args(&strings(&["--ros-args", "-p", "a:=1", "--ros-args", "-p", "b:=2"]));
    assert!(app.is_empty());
    assert_eq!(ros, strings(&["-p", "a:=1", "-p", "b:=2"]));
    let (app, ros) = split_args(&strings(&["x", "-r", "y"]));
    assert_eq!(app, strings(&["x", "-r", "y"]));
    assert!(ros.is_empty());

    // The split feeds the parser.
    let argv = strings(&["in.yaml", "--ros-args", "-r", "__ns:=/r", "--log-level", "DEBUG"]);
    let (app, ros) = split_args(&argv);
    let args = parse_ros_args(&ros).unwrap();
    assert_eq!(app, strings(&["in.yaml"]));
    assert_eq!(args.namespace_or("/"), "/r");
    assert_eq!(args.log_level.as_deref(), Some("debug"));
}

// ---------------------------------------------------------------------------------------------
// Node name and namespace

#[test]
fn node_and_namespace_remaps() {
    let none = parse_ok(&[]);
    assert_eq!(none, RosArgs::default());
    assert_eq!(none.node_name_or("geoflat"), "geoflat");
    assert_eq!(none.namespace_or("robots/"), "/robots");
    assert_eq!(none.namespace_or(""), "/");
    assert_eq!(none.namespace_or("/"), "/");

    let a = parse_ok(&["-r", "__node:=planner", "--remap", "__ns:=/fleet/one/"]);
    assert_eq!(a.node_name.as_deref(), Some("planner"));
    assert_eq!(a.namespace.as_deref(), Some("/fleet/one"));
    assert_eq!(a.node_name_or("geoflat"), "planner");
    assert_eq!(a.namespace_or("/ignored"), "/fleet/one");
    assert!(a.remaps.is_empty());

    // `__name` is an alias; as in rcl the first rule wins.
    let b = parse_ok(&["-r", "__name:=first", "-r", "__node:=second", "-r", "__ns:=/x", "-r", "__ns:=/y"]);
    assert_eq!(b.node_name_or("d"), "first");
    assert_eq!(b.namespace_or("/"), "/x");
    let root = parse_ok(&["-r", "__ns:=/"]);
    assert_eq!(root.namespace_or("/other"), "/");
}

#[test]
fn node_and_namespace_remap_errors() {
    let cases: &[(&str, &str)] = &[
        ("__node:=1robot", "invalid remap rule `__node:=1robot`: node name `1robot`: `1robot` starts with a digit"),
        ("__node:=a/b", "invalid remap rule `__node:=a/b`: node name `a/b`: invalid character `/`"),
        ("__node:=", "invalid remap rule `__node:=`: node name ``: empty"),
        ("__ns:=fleet", "invalid remap rule `__ns:=fleet`: namespace `fleet` must be absolute (start with `/`)"),
        ("__ns:=/a//b", "invalid remap rule `__ns:=/a//b`: namespace `/a//b`: contains `//`"),
        ("__ns:=/a-b", "invalid remap rule `__ns:=/a-b`: namespace `/a-b`: invalid character `-`"),
        ("talker:__node:=x", "invalid remap rule `talker:__node:=x`: node-scoped `__node` rules are not supported"),
        ("talker:__ns:=/x", "invalid remap rule `talker:__ns:=/x`: node-scoped `__ns` rules are not supported"),
    ];
    for (rule, msg) in cases {
        let e = parse_err(&["-r", rule]);
        assert!(matches!(e, ArgsError::InvalidRemap { .. }), "{rule}: {e:?}");
        assert_eq!(e.to_string(), *msg);
    }
}

// ---------------------------------------------------------------------------------------------
// Topic remaps and name resolution

#[test]
fn resolve_expands_without_remaps() {
    let a = RosArgs::default();
    assert_eq!(a.resolve_name("chatter", "talker", "/demo").unwrap(), "/demo/chatter");
    assert_eq!(a.resolve_name("chatter", "talker", "/").unwrap(), "/chatter");
    assert_eq!(a.resolve_name("chatter", "talker", "demo/").unwrap(), "/demo/chatter");
    assert_eq!(a.resolve_name("a/b_2", "talker", "/demo").unwrap(), "/demo/a/b_2");
    assert_eq!(a.resolve_name("~", "talker", "/demo").unwrap(), "/demo/talker");
    assert_eq!(a.resolve_name("~/plan", "talker", "/demo").unwrap(), "/demo/talker/plan");
    assert_eq!(a.resolve_name("~/plan", "talker", "/").unwrap(), "/talker/plan");
    assert_eq!(a.resolve_name("/abs/x", "talker", "/demo").unwrap(), "/abs/x");
}

#[test]
fn resolve_applies_topic_remaps() {
    let a = parse_ok(&[
        "-r",
        "chatter:=talk", // relative -> relative
        "-r",
        "~/plan:=/global/plan", // private -> absolute
        "-r",
        "/abs/in:=~/in", // absolute -> private
        "-r",
        "other:cmd:=cmd_other", // only for node `other`
        "-r",
        "cmd:=cmd_all",
        "-r",
        "cmd:=never", // shadowed: the first match wins
        "-r",
        "__node:=renamed",
    ]);
    assert_eq!(a.node_name_or("x"), "renamed");
    assert_eq!(a.remaps.len(), 6);
    assert_eq!(a.remaps[0], Remap { node: None, from: "chatter".into(), to: "talk".into() });
    assert_eq!(a.remaps[3], Remap { node: Some("other".into()), from: "cmd".into(), to: "cmd_other".into() });

    let r = |name: &str, node: &str, ns: &str| a.resolve_name(name, node, ns).unwrap();
    assert_eq!(r("chatter", "n", "/demo"), "/demo/talk");
    // Matching is on fully qualified names: the absolute spelling matches the relative rule.
    assert_eq!(r("/demo/chatter", "n", "/demo"), "/demo/talk");
    assert_eq!(r("/chatter", "n", "/demo"), "/chatter");
    assert_eq!(r("chatter", "n", "/"), "/talk");
    assert_eq!(r("~/plan", "n", "/demo"), "/global/plan");
    assert_eq!(r("/demo/n/plan", "n", "/demo"), "/global/plan");
    assert_eq!(r("~/plan", "m", "/demo"), "/global/plan");
    assert_eq!(r("plan", "n", "/demo"), "/demo/plan");
    assert_eq!(r("/abs/in", "n", "/demo"), "/demo/n/in");
    assert_eq!(r("cmd", "n", "/demo"), "/demo/cmd_all");
    assert_eq!(r("cmd", "other", "/demo"), "/demo/cmd_other");
    assert_eq!(r("unmapped", "n", "/demo"), "/demo/unmapped");
}

#[test]
fn resolve_name_validation_errors() {
    let a = RosArgs::default();
    let name_err = |name: &str| match a.resolve_name(name, "n", "/demo") {
        Err(e @ ArgsError::InvalidName { .. }) => e.to_string(),
        other => panic!("{name}: {other:?}"),
    };
    assert_eq!(name_err(""), "invalid name ``: empty");
    assert_eq!(name_err("a//b"), "invalid name `a//b`: contains `//`");
    assert_eq!(name_err("/a/"), "invalid name `/a/`: ends with `/`");
    assert_eq!(name_err("/"), "invalid name `/`: `/` is not a name");
    assert_eq!(name_err("2fast"), "invalid name `2fast`: `2fast` starts with a digit");
    assert_eq!(name_err("ok/9lives"), "invalid name `ok/9lives`: `9lives` starts with a digit");
    assert_eq!(name_err("a b"), "invalid name `a b`: invalid character ` `");
    assert_eq!(name_err("a-b"), "invalid name `a-b`: invalid character `-`");
    assert_eq!(name_err("a~b"), "invalid name `a~b`: invalid character `~`");
    assert_eq!(name_err("~plan"), "invalid name `~plan`: `~` must be followed by `/`");
    assert_eq!(name_err("~/a//b"), "invalid name `~/a//b`: contains `//`");

    let e = a.resolve_name("x", "1n", "/demo").unwrap_err();
    assert_eq!(e.to_string(), "invalid node name `1n`: `1n` starts with a digit");
    let e = a.resolve_name("x", "", "/demo").unwrap_err();
    assert_eq!(e.to_string(), "invalid node name ``: empty");
    let e = a.resolve_name("x", "n", "/de mo").unwrap_err();
    assert_eq!(e.to_string(), "invalid namespace `/de mo`: invalid character ` `");
    let e = a.resolve_name("x", "n", "/a//b").unwrap_err();
    assert_eq!(e.to_string(), "invalid namespace `/a//b`: contains `//`");
}

#[test]
fn topic_remap_errors() {
    let cases: &[(&str, &str)] = &[
        ("chatter", "invalid remap rule `chatter`: expected `FROM:=TO`"),
        (":=x", "invalid remap rule `:=x`: ``: empty"),
        ("a:=", "invalid remap rule `a:=`: ``: empty"),
        ("a//b:=c", "invalid remap rule `a//b:=c`: `a//b`: contains `//`"),
        ("a:=c/", "invalid remap rule `a:=c/`: `c/`: ends with `/`"),
        ("a:=1c", "invalid remap rule `a:=1c`: `1c`: `1c` starts with a digit"),
        ("~x:=c", "invalid remap rule `~x:=c`: `~x`: `~` must be followed by `/`"),
        ("a:=b:=c", "invalid remap rule `a:=b:=c`: `b:=c`: invalid character `:`"),
        ("no de:a:=b", "invalid remap rule `no de:a:=b`: node name `no de`: invalid character ` `"),
        ("rostopic://a:=b", "invalid remap rule `rostopic://a:=b`: `rostopic://` and `rosservice://` prefixes are not supported"),
    ];
    for (rule, msg) in cases {
        let e = parse_err(&["--remap", rule]);
        assert!(matches!(e, ArgsError::InvalidRemap { .. }), "{rule}: {e:?}");
        assert_eq!(e.to_string(), *msg, "{rule}");
    }
}

// ---------------------------------------------------------------------------------------------
// `-p` values

#[test]
fn param_value_types() {
    assert_eq!(p("flag:=true"), ParamValue::Bool(true));
    assert_eq!(p("flag:=false"), ParamValue::Bool(false));
    assert_eq!(p("n:=16"), ParamValue::Integer(16));
    assert_eq!(p("n:=-3"), ParamValue::Integer(-3));
    assert_eq!(p("n:=0x10"), ParamValue::Integer(16));
    assert_eq!(p("x:=2.5"), ParamValue::Double(2.5));
    assert_eq!(p("x:=1e-3"), ParamValue::Double(1e-3));
    assert_eq!(p("x:=.5"), ParamValue::Double(0.5));
    assert_eq!(p("x:=-1.5e2"), ParamValue::Double(-150.0));
    assert_eq!(p("s:=robots/x.yaml"), ParamValue::String("robots/x.yaml".into()));
    assert_eq!(p("s:=hello world"), ParamValue::String("hello world".into()));
    assert_eq!(p("s:=yes"), ParamValue::String("yes".into()));
    assert_eq!(p("s:='123'"), ParamValue::String("123".into()));
    assert_eq!(p("s:=\"true\""), ParamValue::String("true".into()));
    assert_eq!(p("s:=''"), ParamValue::String(String::new()));
    assert_eq!(p("s:=a:=b"), ParamValue::String("a:=b".into()));
    assert_eq!(p("b:=[true, false, true]"), ParamValue::BoolArray(vec![true, false, true]));
    assert_eq!(p("i:=[1, 2, -3]"), ParamValue::IntegerArray(vec![1, 2, -3]));
    assert_eq!(p("d:=[0.5, 1e1]"), ParamValue::DoubleArray(vec![0.5, 10.0]));
    assert_eq!(p("d:=[1, 2.5, 3]"), ParamValue::DoubleArray(vec![1.0, 2.5, 3.0]));
    assert_eq!(p("s:=[a, 'b c', \"1\"]"), ParamValue::StringArray(vec!["a".into(), "b c".into(), "1".into()]));

    // Dotted names; `node:` scoping.
    let a = parse_ok(&["-p", "solver.elements:=16", "--param", "talker:rate:=2.0", "-p", "/ns/*:k:=1"]);
    assert_eq!(a.params[0], (None, "solver.elements".to_string(), ParamValue::Integer(16)));
    assert_eq!(a.params[1], (Some("talker".to_string()), "rate".to_string(), ParamValue::Double(2.0)));
    assert_eq!(a.params[2], (Some("/ns/*".to_string()), "k".to_string(), ParamValue::Integer(1)));
    assert_eq!(a.param("anyone", "solver.elements"), Some(&ParamValue::Integer(16)));
    assert_eq!(a.param("talker", "rate"), Some(&ParamValue::Double(2.0)));
    assert_eq!(a.param("listener", "rate"), None);
    assert_eq!(a.param("/ns/any", "k"), Some(&ParamValue::Integer(1)));
    assert_eq!(a.param("/ns/deeper/any", "k"), None);
    assert_eq!(a.param("talker", "missing"), None);
}

#[test]
fn param_rule_errors() {
    assert_eq!(param_err("rate"), "invalid parameter rule `rate`: expected `NAME:=VALUE`");
    assert_eq!(param_err(":=1"), "invalid parameter rule `:=1`: parameter name ``: empty");
    assert_eq!(param_err("a..b:=1"), "invalid parameter rule `a..b:=1`: parameter name `a..b`: empty component between dots");
    assert_eq!(param_err("a b:=1"), "invalid parameter rule `a b:=1`: parameter name `a b`: invalid character ` `");
    assert_eq!(param_err("n:a:b:=1"), "invalid parameter rule `n:a:b:=1`: parameter name `a:b`: invalid character `:`");
    assert_eq!(param_err("n-1:a:=1"), "invalid parameter rule `n-1:a:=1`: node `n-1`: invalid character `-`");
    assert_eq!(param_err("a:="), "invalid parameter rule `a:=`: null is not a parameter value");
    assert_eq!(param_err("a:=~"), "invalid parameter rule `a:=~`: null is not a parameter value");
    assert_eq!(param_err("a:={b: 1}"), "invalid parameter rule `a:={b: 1}`: a map is not a parameter value");
    assert_eq!(param_err("a:=[]"), "invalid parameter rule `a:=[]`: an empty array has no element type");
    assert_eq!(param_err("a:=[1, x]"), "invalid parameter rule `a:=[1, x]`: array elements must all be booleans, all numbers or all strings");
    assert_eq!(param_err("a:=[true, 1]"), "invalid parameter rule `a:=[true, 1]`: array elements must all be booleans, all numbers or all strings");
    assert_eq!(param_err("a:=[[1], [2]]"), "invalid parameter rule `a:=[[1], [2]]`: nested arrays are not parameter values");
    assert_eq!(param_err("a:=[1, null]"), "invalid parameter rule `a:=[1, null]`: array element: null is not a parameter value");
    assert_eq!(param_err("a:=9223372036854775808"), "invalid parameter rule `a:=9223372036854775808`: integer 9223372036854775808 does not fit in 64 bits");
    let msg = param_err("a:=[1, 2");
    assert!(msg.starts_with("invalid parameter rule `a:=[1, 2`: invalid YAML value: "), "{msg}");
}

// ---------------------------------------------------------------------------------------------
// Params files

#[test]
fn params_file_plain_and_nested() {
    let file = params_file(
        "plain",
        "geoflat:\n  ros__parameters:\n    problem_file: robots/x.yaml\n    use_sim_time: false\n    \
         solver:\n      elements: 16\n      tol: 1.0e-9\n      deep:\n        names: [a, b]\n    gains: [1, 2.5]\n",
    );
    let a = parse_ok(&["--params-file", &file]);
    let key = Some("geoflat".to_string());
    assert_eq!(
        a.params,
        vec![
            (key.clone(), "problem_file".to_string(), ParamValue::String("robots/x.yaml".into())),
            (key.clone(), "use_sim_time".to_string(), ParamValue::Bool(false)),
            (key.clone(), "solver.elements".to_string(), ParamValue::Integer(16)),
            (key.clone(), "solver.tol".to_string(), ParamValue::Double(1e-9)),
            (key.clone(), "solver.deep.names".to_string(), ParamValue::StringArray(vec!["a".into(), "b".into()])),
            (key, "gains".to_string(), ParamValue::DoubleArray(vec![1.0, 2.5])),
        ]
    );
    // A plain node key matches the node in any namespace, and only that node.
    assert_eq!(a.param("geoflat", "solver.elements"), Some(&ParamValue::Integer(16)));
    assert_eq!(a.param("/some/ns/geoflat", "solver.elements"), Some(&ParamValue::Integer(16)));
    assert_eq!(a.param("other", "solver.elements"), None);
    assert_eq!(a.param("geoflat", "solver"), None);
}

#[test]
fn params_file_wildcards_and_qualified_names() {
    let file = params_file(
        "wild",
        r#"
/**:
  ros__parameters:
    all: 1
"*":
  ros__parameters:
    star: 2
/fleet/geoflat:
  ros__parameters:
    fq: 3
/**/geoflat:
  ros__parameters:
    any_ns: 4
/fleet:
  planner:
    ros__parameters:
      nested_ns: 5
/fleet/*:
  ros__parameters:
    in_fleet: 6
other:
  ros__parameters:
    all: 7
"#,
    );
    let a = parse_ok(&["-r", "__ns:=/fleet", "--params-file", &file]);
    assert_eq!(a.params[4].0.as_deref(), Some("/fleet/planner"));
    let get = |node: &str, name: &str| a.param(node, name).cloned();
    let int = |i| Some(ParamValue::Integer(i));

    // `/**` and `*` apply to every node; `other` overrides `all` for itself only.
    assert_eq!(get("geoflat", "all"), int(1));
    assert_eq!(get("/x/y/z", "all"), int(1));
    assert_eq!(get("other", "all"), int(7));
    assert_eq!(get("/deep/ns/other", "all"), int(7));
    assert_eq!(get("anything", "star"), int(2));
    // Plain names take the namespace from `__ns`.
    assert_eq!(get("geoflat", "fq"), int(3));
    assert_eq!(get("/fleet/geoflat", "fq"), int(3));
    assert_eq!(get("/elsewhere/geoflat", "fq"), None);
    assert_eq!(get("/geoflat", "any_ns"), int(4));
    assert_eq!(get("/a/b/geoflat", "any_ns"), int(4));
    assert_eq!(get("/a/b/geoflatx", "any_ns"), None);
    assert_eq!(get("planner", "nested_ns"), int(5));
    assert_eq!(get("/other/planner", "nested_ns"), None);
    assert_eq!(get("planner", "in_fleet"), int(6));
    assert_eq!(get("/fleet/sub/planner", "in_fleet"), None);

    // Without `__ns`, a plain node name lives in the root namespace.
    let b = parse_ok(&["--params-file", &file]);
    assert_eq!(b.param("geoflat", "fq"), None);
    assert_eq!(b.param("geoflat", "any_ns"), Some(&ParamValue::Integer(4)));
}

#[test]
fn last_assignment_wins_between_files_and_p() {
    let file = params_file("order", "geoflat:\n  ros__parameters:\n    a: 1\n    b: 1\n    c: file\n");
    let a = parse_ok(&["-p", "a:=0", "--params-file", &file, "-p", "b:=2", "-p", "geoflat:c:=late"]);
    assert_eq!(a.params.len(), 6);
    assert_eq!(a.param("geoflat", "a"), Some(&ParamValue::Integer(1))); // file after -p
    assert_eq!(a.param("geoflat", "b"), Some(&ParamValue::Integer(2))); // -p after file
    assert_eq!(a.param("geoflat", "c"), Some(&ParamValue::String("late".into())));
    // Entries for `geoflat` do not leak to other nodes: they see the global -p values only.
    assert_eq!(a.param("other", "a"), Some(&ParamValue::Integer(0)));
    assert_eq!(a.param("other", "b"), Some(&ParamValue::Integer(2)));
    assert_eq!(a.param("other", "c"), None);
    // The same file twice: still in place.
    let b = parse_ok(&["--params-file", &file, "-p", "a:=9", "--params-file", &file]);
    assert_eq!(b.param("geoflat", "a"), Some(&ParamValue::Integer(1)));
    assert_eq!(b.param("x", "a"), Some(&ParamValue::Integer(9)));
}

#[test]
fn params_file_errors() {
    let err = |name: &str, text: &str| {
        let file = params_file(name, text);
        match parse_err(&["--params-file", &file]) {
            ArgsError::ParamsFile { file: f, reason } => {
                assert_eq!(f, file);
                let shown = ArgsError::ParamsFile { file: f, reason: reason.clone() }.to_string();
                assert_eq!(shown, format!("params file `{file}`: {reason}"));
                reason
            }
            e => panic!("{name}: unexpected error {e:?}"),
        }
    };
    let missing = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("ros_args_does_not_exist.yaml");
    let missing = missing.to_str().unwrap();
    let e = parse_err(&["--params-file", missing]);
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("params file `{missing}`: cannot read: ")), "{msg}");

    let bad_yaml = err("bad_yaml", "geoflat: [1, 2\n");
    assert!(bad_yaml.starts_with("invalid YAML: "), "{bad_yaml}");
    assert_eq!(err("scalar", "42\n"), "expected a map from node names to `ros__parameters`");
    assert_eq!(err("empty", ""), "expected a map from node names to `ros__parameters`");
    assert_eq!(err("no_ros_params", "geoflat:\n  problem_file: x.yaml\n"), "no `ros__parameters` for node `geoflat` (found `problem_file`)");
    assert_eq!(err("no_ros_params_nested", "geoflat:\n  solver:\n    elements: 3\n"), "no `ros__parameters` for node `geoflat/solver` (found `elements`)");
    assert_eq!(err("node_scalar", "geoflat: 3\n"), "no `ros__parameters` for node `geoflat`");
    assert_eq!(err("node_empty", "geoflat: {}\n"), "no `ros__parameters` for node `geoflat`");
    assert_eq!(err("ros_params_list", "geoflat:\n  ros__parameters: [1]\n"), "node `geoflat`: `ros__parameters` must be a map");
    assert_eq!(
        err("null", "geoflat:\n  ros__parameters:\n    solver:\n      elements:\n"),
        "node `geoflat`, parameter `solver.elements`: null is not a parameter value"
    );
    assert_eq!(
        err("mixed", "geoflat:\n  ros__parameters:\n    v: [1, a]\n"),
        "node `geoflat`, parameter `v`: array elements must all be booleans, all numbers or all strings"
    );
    assert_eq!(
        err("list_of_maps", "geoflat:\n  ros__parameters:\n    v: [{a: 1}]\n"),
        "node `geoflat`, parameter `v`: array element: a map is not a parameter value"
    );
    assert_eq!(err("int_key", "geoflat:\n  ros__parameters:\n    1: x\n"), "key `1` is not a string");
    assert_eq!(err("bad_node", "\"a b\":\n  ros__parameters:\n    x: 1\n"), "node `a b`: invalid character ` `");
    assert_eq!(err("bad_param_name", "geoflat:\n  ros__parameters:\n    \"a b\": 1\n"), "node `geoflat`, parameter name `a b`: invalid character ` `");
}

// ---------------------------------------------------------------------------------------------
// Other flags and argument errors

#[test]
fn log_level_and_ignored_flags() {
    let a = parse_ok(&[
        "--log-level",
        "info",
        "-e",
        "/enclave",
        "--enclave",
        "/x",
        "--disable-rosout-logs",
        "--enable-rosout-logs",
        "--disable-stdout-logs",
        "--disable-external-lib-logs",
        "--log-level",
        "rcl:=Fatal",
        "--log-level",
        "WARN",
    ]);
    assert_eq!(a.log_level.as_deref(), Some("warn"));
    assert_eq!(RosArgs { log_level: None, ..a }, RosArgs::default());

    let e = parse_err(&["--log-level", "verbose"]);
    assert_eq!(e.to_string(), "invalid log level `verbose` (expected unset, debug, info, warn, error or fatal)");
    let e = parse_err(&["--log-level", "rcl:=loud"]);
    assert_eq!(e, ArgsError::InvalidLogLevel("rcl:=loud".into()));
}

#[test]
fn unknown_and_incomplete_arguments() {
    let e = parse_err(&["-r", "__node:=a", "--remap-all", "x"]);
    assert_eq!(e.to_string(), "unknown ROS argument `--remap-all`");
    let e = parse_err(&["__node:=a"]);
    assert_eq!(e, ArgsError::UnknownArgument("__node:=a".into()));
    let e = parse_err(&["--ros-args"]);
    assert_eq!(e.to_string(), "unknown ROS argument `--ros-args`");
    for flag in ["-r", "--remap", "-p", "--param", "--params-file", "--log-level", "-e", "--enclave"] {
        let e = parse_err(&["--disable-rosout-logs", flag]);
        assert_eq!(e.to_string(), format!("ROS argument `{flag}` needs a value"));
    }
    // A section ended by `--` right after a flag leaves the flag without its value.
    let (_, ros) = split_args(&strings(&["--ros-args", "-p", "--", "a:=1"]));
    assert_eq!(parse_ros_args(&ros).unwrap_err(), ArgsError::MissingValue("-p".into()));
}
