//! Tests of the URScript interpreter: what compiles, what a controller refuses, and tcfcal's
//! control script driving the virtual cell.

use std::sync::Arc;

use super::{CompileError, Runtime, TickOutcome, compile};
use crate::cell::VirtualCell;
use crate::registers::RegisterFile;
use crate::robot::Sample;
use crate::ur::registers as reg;
use crate::ur::script::{ScriptOptions, control_script};

fn refused(text: &str) -> CompileError {
    compile(text).expect_err("the program must be refused")
}

#[test]
fn the_control_script_compiles() {
    let text = control_script(&ScriptOptions::default()).expect("script");
    let program = compile(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(program.name(), "tcfcal_control");
}

/// Runs `text` on a fast cell for up to `ticks` ticks or until `until` holds.
fn run(
    text: &str,
    ticks: usize,
    regs: &mut RegisterFile,
    mut until: impl FnMut(&mut RegisterFile, &Sample, usize) -> bool,
) -> (TickOutcome, Runtime, VirtualCell, Option<Sample>) {
    let program = Arc::new(compile(text).unwrap_or_else(|e| panic!("{e}")));
    let mut cell = VirtualCell::new("ideal", 1, 1000.0).expect("cell");
    let mut runtime = Runtime::start(program);
    let mut samples = Vec::new();
    let mut n = 0;
    let mut last = None;
    while n < ticks {
        samples.clear();
        if !cell.tick(&mut samples).expect("tick") {
            std::thread::yield_now();
            continue;
        }
        for s in &samples {
            n += 1;
            last = Some(*s);
            let outcome = runtime.tick(s, regs, &mut cell);
            if outcome != TickOutcome::Running || until(regs, s, n) {
                return (outcome, runtime, cell, last);
            }
        }
    }
    (TickOutcome::Running, runtime, cell, last)
}

fn runtime_error(text: &str) -> super::RuntimeError {
    match run(text, 200, &mut RegisterFile::default(), |_, _, _| false).0 {
        TickOutcome::Failed(e) => e,
        other => panic!("expected a runtime error, got {other:?}"),
    }
}

#[test]
fn a_text_not_starting_with_def_is_refused() {
    let e = refused("x = 1\ndef f():\nend\n");
    assert_eq!((e.line, e.column), (1, 1));
    assert!(e.text.contains("`def` or `sec`"), "{e}");
    let e = refused("  def f():\n  sync()\nend\n");
    assert!(e.text.contains("`def` or `sec`"), "{e}");
}

#[test]
fn unbalanced_blocks_are_refused() {
    let e = refused("def f():\n  while True:\n    sync()\nend\n");
    assert!(e.text.contains("has no `end`"), "{e}");
    assert_eq!(e.line, 1, "{e}");
    let e = refused("def f():\n  sync()\n  end\nend\n");
    assert!(e.text.contains("after the end of the program"), "{e}");
    assert_eq!(e.line, 4, "{e}");
    let e = refused(
        "def f():\n  if True:\n    sync()\n  else:\n    sync()\n  elif False:\n  end\nend\n",
    );
    assert!(e.text.contains("syntax error"), "{e}");
}

/// Any text parses in bounded stack: deep nesting is a syntax error, not a crash.
#[test]
fn deep_nesting_is_refused() {
    let deep = format!(
        "def f():\n  x = {}1{}\nend\n",
        "(".repeat(10_000),
        ")".repeat(10_000)
    );
    assert!(refused(&deep).text.contains("nested more than"));
    let minus = format!("def f():\n  x = {}1\nend\n", "-".repeat(10_000));
    assert!(refused(&minus).text.contains("nested more than"));
    let nots = format!("def f():\n  x = {}True\nend\n", "not ".repeat(10_000));
    assert!(refused(&nots).text.contains("nested more than"));
    let mut blocks = String::from("def f():\n");
    for _ in 0..1000 {
        blocks.push_str("if True:\n");
    }
    for _ in 0..1000 {
        blocks.push_str("end\n");
    }
    blocks.push_str("end\n");
    assert!(refused(&blocks).text.contains("nested more than"));
}

#[test]
fn an_unknown_function_is_refused() {
    let e = refused("def f():\n  movejj([0, 0, 0, 0, 0, 0])\nend\n");
    assert!(e.text.contains("unknown function `movejj`"), "{e}");
    assert_eq!((e.line, e.column), (2, 3));
    // URControl's words for it (URCL's test_primary_client.cpp: `calldoesntexist()` in line
    // 2, column 3).
    let text = "def illegal_fun():\n  calldoesntexist()\nend";
    let e = refused(text);
    assert_eq!((e.line, e.column), (2, 3));
    assert_eq!(
        e.report(text),
        "compile_error_name_not_found:calldoesntexist:"
    );
}

#[test]
fn a_wrong_number_of_arguments_is_refused() {
    let e = refused("def f():\n  sync(1)\nend\n");
    assert!(
        e.text.contains("sync takes exactly 0 arguments (1 given)"),
        "{e}"
    );
    let e = refused("def f():\n  x = sin()\nend\n");
    assert!(
        e.text.contains("sin takes exactly 1 arguments (0 given)"),
        "{e}"
    );
    let e = refused("def f():\n  def g(a):\n    return a\n  end\n  x = g(1, 2)\nend\n");
    assert!(
        e.text.contains("g takes exactly 1 arguments (2 given)"),
        "{e}"
    );
    assert!(e.report("").starts_with("Type error: g takes"), "{e}");
    let e = refused("def f():\n  movel(p[0, 0, 0, 0, 0, 0], b=1)\nend\n");
    assert!(e.text.contains("no argument `b`"), "{e}");
}

#[test]
fn an_undefined_variable_is_refused() {
    let e = refused("def f():\n  x = 1\n  y = x + z\nend\n");
    assert!(e.text.contains("undefined variable `z`"), "{e}");
    assert_eq!(e.line, 3);
    // A variable of the program's own level is a global ("Variables on the first scope
    // level ... are treated as global"): a function sees it (URCL reads its constants so).
    compile("def f():\n  a = 1\n  def g():\n    return a\n  end\n  b = g()\nend\n")
        .expect("a program-level variable");
    // A function's own variable is not seen by another function.
    let e = refused(
        "def f():\n  def g():\n    a = 1\n  end\n  def h():\n    return a\n  end\n  b = h()\nend\n",
    );
    assert!(e.text.contains("undefined variable `a`"), "{e}");
    assert_eq!(e.kind, super::CompileErrorKind::NameNotFound("a".into()));
    // A global is seen everywhere.
    compile("def f():\n  global a = 1\n  def g():\n    return a\n  end\n  b = g()\nend\n")
        .expect("a global");
}

#[test]
fn a_type_error_at_run_time_stops_the_program_with_its_line() {
    let e = runtime_error("def f():\n  x = 1\n  sync()\n  y = x + True\nend\n");
    assert_eq!(e.line, 4, "{e}");
    assert!(e.text.contains("type error: int + bool"), "{e}");
    let e = runtime_error("def f():\n  write_output_integer_register(0, 1.5)\nend\n");
    assert!(e.text.contains("not an int"), "{e}");
    let e = runtime_error("def f():\n  if 1:\n    sync()\n  end\nend\n");
    assert!(e.text.contains("condition is a int"), "{e}");
}

/// A loop without `sync()` uses up its thread's time slice and goes on in the next frame;
/// the other threads run meanwhile.
#[test]
fn a_loop_without_sync_is_preempted_each_frame() {
    let text = "def f():\n  global ticks = 0\n  thread spin():\n    i = 0\n    while True:\n      i = i + 1\n    end\n  end\n  t = run spin()\n  while True:\n    ticks = ticks + 1\n    write_output_integer_register(0, ticks)\n    sync()\n  end\nend\n";
    let mut regs = RegisterFile::default();
    let (outcome, ..) = run(text, 30, &mut regs, |_, _, _| false);
    assert_eq!(outcome, TickOutcome::Running);
    assert_eq!(regs.output_int[0], 30);
}

/// The script manual's urmath examples: `ceil(1.43)` returns 2 and `floor(1.53)` 1, as ints
/// ("rounded integer"), so an int register takes them; `norm` of an int is an int (abs), of
/// a float a float (fabs); `d2r(90)` is a float (pi/2).
#[test]
fn ceil_and_floor_give_ints_norm_keeps_the_type_and_d2r_gives_a_float() {
    let text = "def f():\n  write_output_integer_register(0, ceil(1.43))\n  write_output_integer_register(1, floor(1.53))\n  write_output_integer_register(2, ceil(-1.5))\n  write_output_integer_register(3, floor(-1.5))\n  write_output_integer_register(4, norm(-8))\n  write_output_float_register(0, norm(-5.3))\n  write_output_float_register(1, d2r(90))\n  sync()\nend\n";
    let mut regs = RegisterFile::default();
    run(text, 5, &mut regs, |_, _, _| false);
    assert_eq!(regs.output_int[..5], [2, 1, -1, -2, 8]);
    assert_eq!(regs.output_double[0], 5.3);
    assert!((regs.output_double[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    // A float is not an int: the int register refuses `norm` of a float and `d2r`.
    let e = runtime_error("def f():\n  write_output_integer_register(0, norm(-5.3))\nend\n");
    assert!(e.text.contains("not an int"), "{e}");
    let e = runtime_error("def f():\n  write_output_integer_register(0, d2r(90))\nend\n");
    assert!(e.text.contains("not an int"), "{e}");
    let e = runtime_error("def f():\n  x = ceil(10000000000.5)\nend\n");
    assert_eq!(e.line, 2, "{e}");
    assert!(e.text.contains("`ceil`"), "{e}");
}

#[test]
fn a_register_out_of_range_stops_the_program() {
    let e = runtime_error("def f():\n  x = read_input_integer_register(48)\nend\n");
    assert!(e.text.contains("no register 48"), "{e}");
}

#[test]
fn threads_run_join_and_kill() {
    let text = "def f():\n  global n = 0\n  thread count():\n    while True:\n      n = n + 1\n      sync()\n    end\n  end\n  thread once():\n    write_output_integer_register(1, 7)\n  end\n  t = 0\n  if t == 0:\n    t = run count()\n  end\n  if t == 0:\n    write_output_integer_register(3, 1)\n  end\n  o = run once()\n  join o\n  sync()\n  sync()\n  kill t\n  write_output_integer_register(0, n)\n  sync()\n  sync()\n  write_output_integer_register(2, n)\n  while True:\n    sync()\n  end\nend\n";
    let mut regs = RegisterFile::default();
    let (outcome, ..) = run(text, 20, &mut regs, |_, _, _| false);
    assert_eq!(outcome, TickOutcome::Running);
    assert_eq!(regs.output_int[1], 7);
    assert_eq!(regs.output_int[3], 0, "a thread handle is not 0");
    assert!(regs.output_int[0] >= 2, "{}", regs.output_int[0]);
    // Killed: it counts no more.
    assert_eq!(regs.output_int[0], regs.output_int[2]);
}

#[test]
fn the_program_ends_when_its_main_function_returns() {
    let (outcome, ..) = run(
        "def f():\n  sync()\nend\n",
        10,
        &mut RegisterFile::default(),
        |_, _, _| false,
    );
    assert_eq!(outcome, TickOutcome::Finished);
}

/// The control script takes a line and then a circle from the registers, as the UR link
/// sends them; the circle's blended `movec` quarter arcs become one circle of the cell.
#[test]
fn the_control_script_moves_a_line_and_a_circle() {
    let text = control_script(&ScriptOptions::default()).expect("script");
    let mut regs = RegisterFile::default();
    let set_d = |regs: &mut RegisterFile, r: reg::Register, v: f64| {
        regs.input_double[usize::from(r.index)] = v;
    };
    let set_i = |regs: &mut RegisterFile, r: reg::Register, v: i32| {
        regs.input_int[usize::from(r.index)] = v;
    };
    let out = |regs: &RegisterFile, r: reg::Register| regs.output_int[usize::from(r.index)];
    let start = VirtualCell::new("ideal", 1, 1000.0)
        .expect("cell")
        .start_pose();
    let t = start.translation.vector / 1000.0;
    let rv = start.rotation.scaled_axis();
    // A line 20 mm along x.
    set_i(&mut regs, reg::IN_CMD_TYPE, reg::CMD_LINEAR);
    for (r, v) in [
        (reg::IN_TARGET_X, t.x + 0.02),
        (reg::IN_TARGET_Y, t.y),
        (reg::IN_TARGET_Z, t.z),
        (reg::IN_TARGET_RX, rv.x),
        (reg::IN_TARGET_RY, rv.y),
        (reg::IN_TARGET_RZ, rv.z),
        (reg::IN_SPEED, 0.1),
        (reg::IN_ACCEL, 1.0),
    ] {
        set_d(&mut regs, r, v);
    }
    // Then a circle of 10 mm radius from there, 1.25 turns: five quarter arcs.
    let circle = [
        (reg::IN_CENTRE_X, t.x + 0.02 - 0.01),
        (reg::IN_CENTRE_Y, t.y),
        (reg::IN_CENTRE_Z, t.z),
        (reg::IN_AXIS_U_X, 1.0),
        (reg::IN_AXIS_U_Y, 0.0),
        (reg::IN_AXIS_U_Z, 0.0),
        (reg::IN_AXIS_V_X, 0.0),
        (reg::IN_AXIS_V_Y, 1.0),
        (reg::IN_AXIS_V_Z, 0.0),
        (reg::IN_RADIUS, 0.01),
        (reg::IN_START_ANGLE, 0.0),
        (reg::IN_SWEEP, 1.25 * std::f64::consts::TAU),
    ];
    let mut circle_sent = false;
    let (outcome, _, _, last) = run(&text, 50_000, &mut regs, |regs, _, n| {
        if n == 5 {
            set_i(regs, reg::IN_CMD_ID, 1);
        }
        if out(regs, reg::OUT_LAST_OVER_ID) == 1 && !circle_sent {
            circle_sent = true;
            for (r, v) in circle {
                set_d(regs, r, v);
            }
            set_i(regs, reg::IN_CMD_TYPE, reg::CMD_CIRCLE);
            set_i(regs, reg::IN_CMD_ID, 2);
        }
        out(regs, reg::OUT_LAST_OVER_ID) == 2
    });
    assert_eq!(outcome, TickOutcome::Running);
    assert_eq!(out(&regs, reg::OUT_ACK_ID), 2);
    let last = last.expect("samples");
    let moved = last.base_from_flange.translation.vector - start.translation.vector;
    assert!(
        (moved - nalgebra::Vector3::new(10.0, 10.0, 0.0)).norm() < 0.05,
        "{moved:?}"
    );
    // The line and one circle: the five arcs were joined.
    assert_eq!(last.motion.last_over, Some(crate::robot::MotionId(2)));
}

/// `kill` ends a thread and the motion it commands: the robot brakes to rest short of the
/// target, and the thread's next line never runs.
#[test]
fn kill_stops_the_thread_and_its_motion() {
    let text = "def f():\n  thread mover():\n    c = get_target_tcp_pose()\n    movel(p[c[0] + 0.2, c[1], c[2], c[3], c[4], c[5]], a=1.0, v=0.05)\n    write_output_integer_register(1, 1)\n  end\n  t = run mover()\n  i = 0\n  while i < 1000:\n    i = i + 1\n    sync()\n  end\n  kill t\n  write_output_integer_register(0, 1)\n  while True:\n    sync()\n  end\nend\n";
    let mut regs = RegisterFile::default();
    let mut stopped_at = None;
    let (outcome, _, cell, last) = run(text, 20_000, &mut regs, |regs, s, n| {
        if regs.output_int[0] == 1 && s.motion.executing.is_none() && stopped_at.is_none() {
            stopped_at = Some(n);
        }
        stopped_at.is_some_and(|at| n > at + 50)
    });
    assert_eq!(outcome, TickOutcome::Running);
    assert_eq!(regs.output_int[1], 0, "the killed thread went on");
    let moved = (last.expect("samples").base_from_flange.translation.vector
        - cell.start_pose().translation.vector)
        .norm();
    assert!(moved > 1.0 && moved < 50.0, "{moved}");
}

/// Blended arcs on different circles are two motions of the cell, one after the other.
#[test]
fn blended_arcs_on_different_circles_are_two_motions() {
    let text = "def f():\n  c = get_target_tcp_pose()\n  def at(dx, dy):\n    return p[c[0] + dx, c[1] + dy, c[2], c[3], c[4], c[5]]\n  end\n  movec(at(0.01, 0.01), at(0.02, 0), a=1, v=0.05, r=0.001)\n  movec(at(0.025, -0.005), at(0.03, 0), a=1, v=0.05, r=0)\n  write_output_integer_register(0, 1)\n  while True:\n    sync()\n  end\nend\n";
    let mut regs = RegisterFile::default();
    let (outcome, _, cell, last) = run(text, 20_000, &mut regs, |regs, _, _| {
        regs.output_int[0] == 1
    });
    assert_eq!(outcome, TickOutcome::Running);
    let last = last.expect("samples");
    let moved = last.base_from_flange.translation.vector - cell.start_pose().translation.vector;
    assert!(
        (moved - nalgebra::Vector3::new(30.0, 0.0, 0.0)).norm() < 0.05,
        "{moved:?}"
    );
    assert_eq!(last.motion.last_over, Some(crate::robot::MotionId(2)));
}

/// Threads are bounded: a program that keeps starting them stops with a runtime error.
#[test]
fn too_many_threads_stop_the_program() {
    let e = runtime_error(
        "def f():\n  thread w():\n    while True:\n      sync()\n    end\n  end\n  while True:\n    t = run w()\n    sync()\n  end\nend\n",
    );
    assert!(e.text.contains("more than 64 threads"), "{e}");
    assert_eq!(e.line, 8);
}

/// An arc that would turn the tool is not modelled: the program stops, naming the `movec`.
#[test]
fn a_movec_that_turns_the_tool_stops_the_program() {
    let e = runtime_error(
        "def f():\n  c = get_target_tcp_pose()\n  movec(p[c[0] + 0.01, c[1] + 0.01, c[2], c[3], c[4], c[5]], p[c[0] + 0.02, c[1], c[2], c[3] + 0.1, c[4], c[5]], a=1, v=0.05)\nend\n",
    );
    assert_eq!(e.line, 3, "{e}");
    assert!(e.text.contains("movec: pose_to turns the tool"), "{e}");
}

/// Whatever text arrives, the controller answers it without a panic: the control script cut
/// anywhere or without any one of its lines either compiles and runs, or is refused.
#[test]
fn mangled_control_scripts_are_refused_or_run_never_panic() {
    let text = control_script(&ScriptOptions::default()).expect("script");
    for cut in (0..text.len()).step_by(41) {
        if text.is_char_boundary(cut) {
            let _ = compile(&format!("{}\nend\n", &text[..cut]));
        }
    }
    let lines: Vec<&str> = text.lines().collect();
    let mut cell = VirtualCell::new("ideal", 1, 1000.0).expect("cell");
    let mut samples = Vec::new();
    while samples.is_empty() {
        cell.tick(&mut samples).expect("tick");
    }
    let sample = samples[0];
    let mut ran = 0;
    for skip in 0..lines.len() {
        let mangled: Vec<&str> = lines
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != skip)
            .map(|(_, l)| *l)
            .collect();
        if let Ok(program) = compile(&(mangled.join("\n") + "\n")) {
            ran += 1;
            let mut runtime = Runtime::start(Arc::new(program));
            let mut regs = RegisterFile::default();
            for _ in 0..20 {
                if runtime.tick(&sample, &mut regs, &mut cell) != TickOutcome::Running {
                    break;
                }
            }
            runtime.halt(&mut cell);
        }
    }
    // Comment and blank lines, and some statements, can go without a compile error.
    assert!(ran > 10, "{ran}");
}

/// Runs `text` for up to `ticks` ticks with other limits; the outcome and the runtime.
fn run_limited(text: &str, ticks: usize, limits: super::Limits) -> (TickOutcome, Runtime, usize) {
    let program = Arc::new(compile(text).unwrap_or_else(|e| panic!("{e}")));
    let mut cell = VirtualCell::new("ideal", 1, 1000.0).expect("cell");
    let mut runtime = Runtime::with_limits(program, limits);
    let mut regs = RegisterFile::default();
    let mut samples = Vec::new();
    let mut n = 0;
    while n < ticks {
        samples.clear();
        if !cell.tick(&mut samples).expect("tick") {
            std::thread::yield_now();
            continue;
        }
        for s in &samples {
            n += 1;
            assert!(
                runtime.last_tick_work() <= limits.program_budget + 64,
                "a tick ran {} instructions",
                runtime.last_tick_work()
            );
            let outcome = runtime.tick(s, &mut regs, &mut cell);
            if outcome != TickOutcome::Running {
                return (outcome, runtime, n);
            }
        }
    }
    (TickOutcome::Running, runtime, n)
}

/// The constructs of SDU ur_rtde 1.6.5's control script as `RTDEControlInterface` uploads it:
/// a value on the line after `=` and a comment (its register offsets), `x[i] = v` on lists
/// and poses, a parameter named `p` indexed, `while (True):` left by `break`, `global` given
/// inside a function's `if`, a thread handle compared with 0, `async` as a name, a call with a
/// space before its `(`.
#[test]
fn the_constructs_of_ur_rtdes_control_script_run() {
    let text = "def rtde_control():\n# HEADER_BEGIN\n    global reg_offset_float = # float register offset\n24    global speed_thrd = 0\n    def scale_pose(p, factor):\n      p[0] = p[0] * factor\n      p[5] = p[5] * factor\n      return p\n    end\n    thread speed_thread():\n      while (True):\n        sync()\n      end\n    end\n    def start():\n      if speed_thrd == 0:\n        global speed_thrd = run speed_thread()\n      end\n    end\n    q = [0, 0, 0, 0, 0, 0]\n    q[1] = read_input_float_register(0 + reg_offset_float)\n    async = 1\n    pose = scale_pose (p[1, 2, 3, 4, 5, 6], 2)\n    start()\n    while (True):\n        write_output_float_register(0, q[1] + pose[0] + pose[5])\n        if speed_thrd != 0:\n            write_output_integer_register(0, async)\n        end\n        break\n    end\n    write_output_integer_register(1, 2)\n# NODE_CONTROL_LOOP_ENDS\nend\n";
    let mut regs = RegisterFile::default();
    regs.input_double[24] = 0.5;
    let (outcome, ..) = run(text, 10, &mut regs, |_, _, _| false);
    assert_eq!(outcome, TickOutcome::Finished);
    assert_eq!(regs.output_double[0], 0.5 + 2.0 + 12.0);
    assert_eq!(regs.output_int[..2], [1, 2]);
}

/// The constructs of URCL's `external_control.urscript` as URCL fills it: tab indentation,
/// default parameters (with spaces around `=`), keyword arguments, a condition continued
/// after a trailing `or`, a call over several lines, program-level variables read in
/// functions and threads without `global`, list arithmetic, `str_cat`, `popup` with keyword
/// arguments, `kill` of a handle still 0, and `halt`.
#[test]
fn the_constructs_of_urcls_external_control_run() {
    let text = "def externalControl():\n\tMULT_jointstate = 1000000\n\tsteptime = get_steptime()\n\tthread_move = 0\n\tdef step(q, qd, time, is_last_point=False, is_slowing_down = False):\n\t  local str = str_cat(\n\t    str_cat(\"q \", q), str_cat(\n\t      \" t \", time))\n\t  if is_last_point or\n\t     is_slowing_down:\n\t    return 0\n\t  end\n\t  return (q + qd * time) / MULT_jointstate\n\tend\n\tdef stop_here():\n\t  popup(\"stopped\", title=\"External Control\", blocking=False, warning=True)\n\t  halt\n\tend\n\tkill thread_move\n\tr = step([1000000, 2000000], [1000000, 1000000], 2)\n\twrite_output_float_register(0, r[0])\n\twrite_output_float_register(1, r[1])\n\twrite_output_float_register(2, steptime)\n\twrite_output_integer_register(0, step([0], [0], 1, is_slowing_down = True))\n\tstop_here()\n\twrite_output_integer_register(1, 5)\nend\n";
    let mut regs = RegisterFile::default();
    regs.output_int[0] = -1;
    let (outcome, _, cell, _) = run(text, 10, &mut regs, |_, _, _| false);
    assert_eq!(outcome, TickOutcome::Finished, "halt ends the program");
    assert_eq!(regs.output_double[..3], [3.0, 4.0, 1.0 / cell.rate_hz()]);
    assert_eq!(regs.output_int[..2], [0, 0], "nothing after halt ran");
}

#[test]
fn xor_and_lists_longer_than_8_work() {
    let text = "def f():\n  l = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]\n  l[11] = 22\n  write_output_integer_register(0, l[11] + get_list_length(l))\n  if (True xor False) and not (True xor True):\n    write_output_integer_register(1, 1)\n  end\n  i = 0\n  n = 0\n  while i < 10:\n    i = i + 1\n    if i % 2 == 0:\n      continue\n    end\n    n = n + 1\n  end\n  write_output_integer_register(2, n)\nend\n";
    let mut regs = RegisterFile::default();
    run(text, 5, &mut regs, |_, _, _| false);
    assert_eq!(regs.output_int[..3], [34, 1, 5]);
}

#[test]
fn break_outside_a_loop_and_non_constant_defaults_are_refused() {
    assert!(
        refused("def f():\n  break\nend\n")
            .text
            .contains("outside a loop")
    );
    let e = refused("def f():\n  def g(a=get_steptime()):\n    return a\n  end\n  x = g()\nend\n");
    assert!(e.text.contains("must be a constant"), "{e}");
}

/// A syntax error is reported with URControl's text: the line number and the line itself.
#[test]
fn a_syntax_error_is_reported_as_urcontrol_does() {
    let text = "def f():\n  x = (1 +\n  y = 2\nend\n";
    let e = refused(text);
    assert_eq!(e.kind, super::CompileErrorKind::Syntax);
    assert_eq!(
        e.report(text),
        format!(
            "syntax_error_on_line:{}:{}:",
            e.line,
            text.lines().nth(e.line as usize - 1).unwrap_or("")
        )
    );
}

/// A hostile text cannot overflow the stack: a left-deep chain of 200 000 additions (400 KB)
/// and a long chain of indexing are refused at a bounded depth.
#[test]
fn long_chains_are_refused_not_a_stack_overflow() {
    let adds = format!("def f():\n  x = 1{}\nend\n", "+1".repeat(200_000));
    assert!(adds.len() > 400_000);
    let e = refused(&adds);
    assert!(e.text.contains("operations deep"), "{e}");
    let index = format!(
        "def f():\n  x = [1]\n  y = x{}\nend\n",
        "[0]".repeat(100_000)
    );
    assert!(refused(&index).text.contains("operations deep"));
    // Within the bound, a chain compiles and runs.
    let fine = format!(
        "def f():\n  write_output_integer_register(0, 0{})\nend\n",
        "+1".repeat(200)
    );
    let mut regs = RegisterFile::default();
    run(&fine, 3, &mut regs, |_, _, _| false);
    assert_eq!(regs.output_int[0], 200);
}

/// Arithmetic that overflows, or a frequency whose period no clock holds, is a runtime error
/// or accepted, never a panic.
#[test]
fn arithmetic_overflow_is_a_runtime_error() {
    let e = runtime_error("def f():\n  x = -9223372036854775807 - 1\n  y = x % -1\nend\n");
    assert!(e.text.contains("out of the int range"), "{e}");
    assert_eq!(e.line, 3);
    let e = runtime_error("def f():\n  x = 9223372036854775807\n  y = x * 2\nend\n");
    assert!(e.text.contains("out of the int range"), "{e}");
    let (outcome, ..) = run(
        "def f():\n  rtde_set_watchdog(\"input_int_register_0\", 1e-20, \"PAUSE\")\n  sync()\nend\n",
        5,
        &mut RegisterFile::default(),
        |_, _, _| false,
    );
    assert_eq!(outcome, TickOutcome::Finished);
}

/// `rtde_set_watchdog`'s action in the manual's capitals or in lower case.
#[test]
fn the_watchdog_action_is_taken_in_any_case() {
    for action in ["PAUSE", "pause", "Stop", "IGNORE"] {
        let text = format!(
            "def f():\n  rtde_set_watchdog(\"input_int_register_0\", 10, \"{action}\")\nend\n"
        );
        let (outcome, ..) = run(&text, 3, &mut RegisterFile::default(), |_, _, _| false);
        assert_eq!(outcome, TickOutcome::Finished, "{action}");
    }
    let e = runtime_error(
        "def f():\n  rtde_set_watchdog(\"input_int_register_0\", 10, \"halt\")\nend\n",
    );
    assert!(e.text.contains("is not \"ignore\""), "{e}");
}

/// A program cannot take the controller's memory: doubling a string stops it with an
/// out-of-memory error at the program's heap, and a loop of `textmsg` keeps at most a
/// bounded number of texts waiting.
#[test]
fn memory_is_bounded() {
    let (outcome, runtime, _) = run_limited(
        "def f():\n  s = \"0123456789abcdef\"\n  while True:\n    s = str_cat(s, s)\n  end\nend\n",
        200,
        super::Limits::default(),
    );
    match outcome {
        TickOutcome::Failed(e) => assert!(e.text.contains("out of memory"), "{e}"),
        other => panic!("{other:?}"),
    }
    assert!(runtime.heap_bytes() <= super::value::HEAP_BYTES);
    let (outcome, mut runtime, _) = run_limited(
        "def f():\n  s = \"0123456789\"\n  while True:\n    textmsg(s, s)\n  end\nend\n",
        20,
        super::Limits::default(),
    );
    assert_eq!(outcome, TickOutcome::Running);
    let (texts, dropped) = runtime.take_messages();
    assert_eq!(texts.len(), super::call::MAX_MESSAGES);
    assert!(dropped > 10_000, "{dropped}");
}

/// Many threads looping without `sync()` want more than the controller has in a frame: the
/// program's work per tick stays within its budget, and after a while the program stops with
/// URControl's "Runtime is too much behind". One such thread alone is only preempted.
#[test]
fn a_program_that_hogs_the_controller_is_stopped() {
    let mut text = String::from(
        "def f():\n  thread spin():\n    i = 0\n    while True:\n      i = i + 1\n    end\n  end\n",
    );
    for k in 0..60 {
        text.push_str(&format!("  t{k} = run spin()\n"));
    }
    text.push_str("  while True:\n    sync()\n  end\nend\n");
    let limits = super::Limits::default();
    let (outcome, _, ticks) = run_limited(&text, 500, limits);
    match outcome {
        TickOutcome::Failed(e) => assert_eq!(e.text, super::TOO_MUCH_BEHIND),
        other => panic!("{other:?}"),
    }
    assert!(ticks <= limits.behind_frames as usize + 2, "{ticks}");
    let one = "def f():\n  thread spin():\n    i = 0\n    while True:\n      i = i + 1\n    end\n  end\n  t = run spin()\n  while True:\n    sync()\n  end\nend\n";
    let (outcome, ..) = run_limited(one, 200, limits);
    assert_eq!(outcome, TickOutcome::Running);
}

/// A secondary program runs to its end in one tick; one that would wait is "Runtime is too
/// much behind".
#[test]
fn a_secondary_program_runs_within_one_tick() {
    let text = "sec setup():\n  write_output_integer_register(0, 3)\n  set_payload(1.5, [0, 0, 0.1])\nend\n";
    let program = compile(text).expect("sec");
    assert!(program.is_secondary());
    let (outcome, _, ticks) = run_limited(text, 5, super::Limits::default());
    assert_eq!((outcome, ticks), (TickOutcome::Finished, 1));
    let (outcome, ..) = run_limited("sec s():\n  sleep(0.1)\nend\n", 5, super::Limits::default());
    match outcome {
        TickOutcome::Failed(e) => assert_eq!(e.text, super::TOO_MUCH_BEHIND),
        other => panic!("{other:?}"),
    }
}

/// `sleep(t)` waits t seconds of controller time; `movel` with a time takes that time.
#[test]
fn sleep_and_movel_with_a_time_take_their_time() {
    let text = "def f():\n  t0 = time()\n  sleep(0.1)\n  write_output_float_register(0, time() - t0)\n  c = get_target_tcp_pose()\n  t1 = time()\n  movel(p[c[0] + 0.01, c[1], c[2], c[3], c[4], c[5]], t=0.5)\n  write_output_float_register(1, time() - t1)\nend\n";
    let mut regs = RegisterFile::default();
    let (outcome, _, cell, last) = run(text, 50_000, &mut regs, |_, _, _| false);
    assert_eq!(outcome, TickOutcome::Finished);
    assert!(
        (regs.output_double[0] - 0.1).abs() < 0.0051,
        "{}",
        regs.output_double[0]
    );
    assert!(
        (regs.output_double[1] - 0.5).abs() < 0.011,
        "{}",
        regs.output_double[1]
    );
    let moved = last.expect("samples").base_from_flange.translation.vector
        - cell.start_pose().translation.vector;
    assert!((moved.x - 10.0).abs() < 0.05, "{moved:?}");
}

/// A loop of blended arcs that do not join into one circle waits for the earlier arc before
/// it queues more: at most two motions are queued, not one per pass of the loop.
#[test]
fn a_loop_of_blended_arcs_waits_for_the_robot() {
    let text = "def f():\n  c = get_target_tcp_pose()\n  def at(dx, dy):\n    return p[c[0] + dx, c[1] + dy, c[2], c[3], c[4], c[5]]\n  end\n  n = 0\n  while True:\n    movec(at(0.005, 0.005), at(0.01, 0), a=1, v=0.05, r=0.001)\n    movec(at(0.005, -0.002), at(0, 0), a=1, v=0.05, r=0.001)\n    n = n + 1\n    write_output_integer_register(0, n)\n  end\nend\n";
    let mut regs = RegisterFile::default();
    let (outcome, ..) = run(text, 300, &mut regs, |_, _, _| false);
    assert_eq!(outcome, TickOutcome::Running);
    assert!(
        regs.output_int[0] <= 2,
        "{} passes queued",
        regs.output_int[0]
    );
}
