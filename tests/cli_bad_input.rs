//! The bad-input catalogue of the command line (issue 10): each case is a named test with the
//! message fragment it must print and the exit status it must end with. Every case also
//! checks that nothing panicked and that no temporary file is left in its directory.
//! Exit statuses: 0 success, 1 a failure, 2 a usage error, 128 + N death by signal N.

mod common;

use cadapt::io::msh::{self, Encoding};
use cadapt::mesh::{Mesh, TetId, VertId};
use common::{cad, repo, text};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A case's scratch directory and the paths it uses.
struct Case {
    dir: tempfile::TempDir,
}

impl Case {
    fn new() -> Self {
        Case {
            dir: tempfile::tempdir().unwrap(),
        }
    }
    /// A path in the scratch directory.
    fn p(&self, name: &str) -> String {
        self.dir.path().join(name).display().to_string()
    }
    /// Write `body` to `name` in the scratch directory; its path.
    fn file(&self, name: &str, body: impl AsRef<[u8]>) -> String {
        std::fs::write(self.p(name), body).unwrap();
        self.p(name)
    }
    /// Write `mesh` as MSH 4.1 under `name`; its path.
    fn mesh(&self, name: &str, mesh: &Mesh) -> String {
        msh::write(Path::new(&self.p(name)), mesh, Encoding::Ascii).unwrap();
        self.p(name)
    }
    /// Temporaries left in the scratch directory.
    fn leftovers(&self) -> Vec<String> {
        std::fs::read_dir(self.dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }
}

fn cmd(args: &[String]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cadapt"));
    c.args(args);
    c
}

/// Run `args`; assert the exit status, the message and that nothing was left half done.
fn expect(case: &Case, args: &[String], status: i32, want: &str) -> Output {
    let o = cmd(args).output().expect("run cadapt");
    check(case, args, &o, status, want);
    o
}

fn check(case: &Case, args: &[String], o: &Output, status: i32, want: &str) {
    let t = text(o);
    assert_eq!(o.status.code(), Some(status), "{args:?}: {t}");
    assert!(t.contains(want), "{args:?}: expected `{want}` in: {t}");
    assert!(
        !t.contains("panicked") && !t.contains("internal error"),
        "{t}"
    );
    assert!(case.leftovers().is_empty(), "left: {:?}", case.leftovers());
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

fn model(name: &str) -> String {
    cad(name).display().to_string()
}

fn mesh(name: &str) -> String {
    repo(&format!("models/{name}/{name}.msh"))
        .display()
        .to_string()
}

fn adapt(case: &Case, metric: &str, extra: &[&str]) -> Vec<String> {
    let mut a = args(&[
        "adapt",
        "--model",
        &model("cube"),
        "--mesh",
        &mesh("cube"),
        "--metric",
        metric,
        "-o",
        &case.p("out.msh"),
    ]);
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn stats(mesh_path: &str, metric: &str, extra: &[&str]) -> Vec<String> {
    let mut a = args(&["stats", "--mesh", mesh_path, "--metric", metric]);
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// The cube's mesh, twice over: the second copy on vertices of its own, shifted by `shift`.
fn doubled_cube(shift: glam::DVec3) -> Mesh {
    let mut m = common::read("models/cube/cube.msh").mesh;
    let verts: Vec<VertId> = m.verts().collect();
    let base = m.vert_capacity();
    for v in &verts {
        let (x, class, params) = (m.coord(*v), m.vert_class(*v), m.vert_params(*v));
        m.add_vertex(x + shift, class, params);
    }
    let copy = |v: VertId| VertId::from_idx(base + v.idx());
    for t in m.tets().collect::<Vec<_>>() {
        let r = m.tet_region(t);
        m.add_tet(m.tet(t).map(copy), r);
    }
    for f in m.tris().collect::<Vec<_>>() {
        let e = m.tri_face(f);
        m.add_tri(m.tri(f).map(copy), e);
    }
    for s in m.segs().collect::<Vec<_>>() {
        let e = m.seg_edge(s);
        m.add_seg(m.seg(s).map(copy), e);
    }
    m
}

/// The cube's mesh with tet `t` inverted.
fn inverted_cube() -> Mesh {
    let mut m = common::read("models/cube/cube.msh").mesh;
    let t = TetId(3);
    let mut tv = m.tet(t);
    let r = m.tet_region(t);
    tv.swap(1, 2);
    m.remove_tet(t);
    m.add_tet(tv, r);
    m
}

const TINY22: &str = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n\
3 0 1 0\n4 0 0 1\n$EndNodes\n$Elements\n1\n1 4 2 1 1 1 2 3 4\n$EndElements\n";

const TINY41: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n\
$Elements\n1 1 1 1\n3 1 4 1\n1 1 2 3 4\n$EndElements\n";

const TINY_MEDIT: &str = "MeshVersionFormatted 2\nDimension 3\nVertices\n4\n0 0 0 0\n1 0 0 0\n\
0 1 0 0\n0 0 1 0\nTetrahedra\n1\n1 2 3 4 1\nEnd\n";

fn sol(sizes: &[f64]) -> String {
    let mut s = format!(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n{}\n1 1\n",
        sizes.len()
    );
    for h in sizes {
        s += &format!("{h:e}\n");
    }
    s + "End\n"
}

// ------------------------------------------------------------ panics, aborts and hangs

#[test]
fn msh22_two_nodes_sections() {
    let c = Case::new();
    let body = TINY22.replace("$Elements", "$Nodes\n1\n9 0 0 2\n$EndNodes\n$Elements");
    let p = c.file("two.msh", body);
    expect(&c, &stats(&p, "iso:1", &[]), 1, "a second $Nodes section");
}

#[test]
fn msh22_huge_element_tag_counts() {
    let c = Case::new();
    for n in ["1000000000000", "4611686018427387904"] {
        let body = TINY22.replace("1 4 2 1 1 1 2 3 4", &format!("1 4 {n} 1 1 1 2 3 4"));
        let p = c.file("tags.msh", body);
        expect(
            &c,
            &stats(&p, "iso:1", &[]),
            1,
            &format!("the number of tags {n} is larger than the file can hold"),
        );
    }
}

fn with_node_data(ints: &str, strings: &str) -> String {
    format!("{TINY41}$NodeData\n{strings}1\n0.0\n{ints}1 1\n2 1\n3 1\n4 1\n$EndNodeData\n")
}

#[test]
fn node_data_huge_integer_tag_count() {
    let c = Case::new();
    let p = c.file(
        "ints.msh",
        with_node_data("1000000000000\n0\n1\n4\n", "1\n\"h\"\n"),
    );
    expect(
        &c,
        &stats(&p, &p, &[]),
        1,
        "the number of integer tags 1000000000000 is larger than the file can hold",
    );
}

#[test]
fn node_data_huge_string_tag_count() {
    let c = Case::new();
    let p = c.file(
        "strs.msh",
        with_node_data("3\n0\n1\n4\n", "1000000000000\n\"h\"\n"),
    );
    expect(
        &c,
        &stats(&p, &p, &[]),
        1,
        "the number of string tags 1000000000000 is larger than the file can hold",
    );
}

#[test]
fn sol_huge_solution_count() {
    let c = Case::new();
    let m = c.file("m.mesh", TINY_MEDIT);
    let s = c.file(
        "m.sol",
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1000000000000 1\n1\n1\n1\n1\nEnd\n",
    );
    expect(
        &c,
        &stats(&m, &s, &[]),
        1,
        "the number of solutions 1000000000000 is larger than the file can hold",
    );
}

#[test]
fn nodes_header_larger_than_its_blocks() {
    // 2e7 nodes announced in a file that holds 4: refused after reserving only what the
    // file could hold (the reservation is bounded by the bytes left, see Cursor::capacity_for).
    let c = Case::new();
    let padding = " ".repeat(20_000_000);
    let body = TINY41.replace(
        "$Nodes\n1 4 1 4",
        &format!("$Nodes\n1 20000000 1 4{padding}"),
    );
    let p = c.file("claims.msh", body);
    expect(
        &c,
        &stats(&p, "iso:1", &[]),
        1,
        "the header announces 20000000 nodes but the blocks hold 4",
    );
}

#[test]
fn tiny_iso_size_is_refused_before_refining() {
    let c = Case::new();
    expect(&c, &adapt(&c, "iso:1e-9", &[]), 1, "more than --max-tets");
    assert!(!Path::new(&c.p("out.msh")).exists());
}

#[test]
fn sol_with_one_tiny_size_and_small_l_up_is_refused() {
    let c = Case::new();
    let n = common::read("models/cube/cube.msh").mesh.n_verts();
    let mut h = vec![0.5; n];
    h[7] = 1e-9;
    let s = c.file("one.sol", sol(&h));
    expect(
        &c,
        &adapt(&c, &s, &["--l-up", "0.1"]),
        1,
        "more than --max-tets",
    );
}

#[test]
fn max_tets_option_is_enforced() {
    let c = Case::new();
    expect(
        &c,
        &adapt(&c, "iso:0.05", &["--max-tets", "1000"]),
        1,
        "more than --max-tets 1000",
    );
}

#[test]
fn stats_into_a_closed_pipe() {
    let c = Case::new();
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let a = stats(&mesh("cube"), "iso:0.1", &[]);
    let o = cmd(&a)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    check(&c, &a, &o, 0, "");
}

#[test]
fn stats_onto_a_full_device() {
    let c = Case::new();
    let a = stats(&mesh("cube"), "iso:0.1", &[]);
    let full = std::fs::File::create("/dev/full").unwrap();
    let o = cmd(&a)
        .stdout(full)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    check(
        &c,
        &a,
        &o,
        1,
        "writing to standard output: No space left on device",
    );
}

// ------------------------------------------------------ silently wrong results, exit 0

#[test]
fn iso_size_that_underflows() {
    let c = Case::new();
    expect(
        &c,
        &stats(&mesh("cube"), "iso:1e-200", &[]),
        1,
        "size 1e-200 is outside 1e-50..1e50",
    );
}

#[test]
fn iso_size_that_overflows() {
    let c = Case::new();
    expect(
        &c,
        &stats(&mesh("cube"), "iso:1e300", &[]),
        1,
        "size 1e300 is outside 1e-50..1e50",
    );
}

#[test]
fn sol_size_that_underflows_names_the_vertex() {
    let c = Case::new();
    let n = common::read("models/cube/cube.msh").mesh.n_verts();
    let mut h = vec![0.5; n];
    h[4] = 1e-200;
    let s = c.file("tiny.sol", sol(&h));
    let o = expect(
        &c,
        &stats(&mesh("cube"), &s, &[]),
        1,
        "vertex 5: desired sizes",
    );
    assert!(text(&o).contains("tiny.sol"), "{}", text(&o));
}

#[test]
fn coincident_copies_fail_check_and_adapt() {
    let c = Case::new();
    let p = c.mesh("twice.msh", &doubled_cube(glam::DVec3::ZERO));
    let json = c.p("check.json");
    expect(
        &c,
        &args(&[
            "check",
            "--model",
            &model("cube"),
            "--mesh",
            &p,
            "--json",
            &json,
        ]),
        1,
        "at the same position as vertex",
    );
    // Past the 50 violations printed: the volume, twice the CAD's.
    let report = std::fs::read_to_string(&json).unwrap();
    assert!(report.contains("is off the CAD volume"), "{report}");
    let mut a = adapt(&c, "iso:0.3", &[]);
    a[4] = p;
    expect(&c, &a, 1, "at the same position as vertex");
    assert!(!Path::new(&c.p("out.msh")).exists());
}

#[test]
fn overlapping_tets_fail_check() {
    let c = Case::new();
    let p = c.mesh(
        "shifted.msh",
        &doubled_cube(glam::DVec3::new(0.013, 0.021, 0.017)),
    );
    expect(
        &c,
        &args(&["check", "--model", &model("cube"), "--mesh", &p]),
        1,
        "(tets overlap)",
    );
}

#[test]
fn classify_refuses_an_inverted_input() {
    let c = Case::new();
    let p = c.mesh("inv.msh", &inverted_cube());
    let a = args(&[
        "classify",
        "--model",
        &model("cube"),
        "--mesh",
        &p,
        "-o",
        &c.p("c.msh"),
    ]);
    expect(&c, &a, 1, "inverted or flat");
    assert!(!Path::new(&c.p("c.msh")).exists());
}

#[test]
fn classify_refuses_an_overlapping_input() {
    let c = Case::new();
    let p = c.mesh("twice.msh", &doubled_cube(glam::DVec3::ZERO));
    let a = args(&[
        "classify",
        "--model",
        &model("cube"),
        "--mesh",
        &p,
        "-o",
        &c.p("c.msh"),
    ]);
    expect(&c, &a, 1, "at the same position as vertex");
    assert!(!Path::new(&c.p("c.msh")).exists());
}

#[test]
fn classify_refuses_what_check_rejects() {
    // baffle.step loses the baffle's inner face (see models/manifest.json): the mesh cannot
    // be classified onto it validly, and classify must say so rather than write it.
    let c = Case::new();
    let step = common::repo_arg("models/baffle/baffle.step");
    let a = args(&[
        "classify",
        "--model",
        &step,
        "--mesh",
        &mesh("baffle"),
        "-o",
        &c.p("c.msh"),
    ]);
    expect(&c, &a, 1, "the classified mesh fails the check");
    assert!(!Path::new(&c.p("c.msh")).exists());
}

#[test]
fn tol_larger_than_the_model() {
    let c = Case::new();
    for cmd in ["classify", "check"] {
        let mut a = args(&[
            cmd,
            "--model",
            &model("cube"),
            "--mesh",
            &mesh("cube"),
            "--tol",
            "1e10",
        ]);
        if cmd == "classify" {
            a.extend(args(&["-o", &c.p("c.msh")]));
        }
        expect(&c, &a, 2, "is not small against the model");
    }
    assert!(!Path::new(&c.p("c.msh")).exists());
}

// ------------------------------------------------------------------------- outputs

#[test]
fn same_path_twice() {
    let c = Case::new();
    let out = c.p("out.msh");
    expect(
        &c,
        &adapt(&c, "iso:0.3", &["--vtu", &out]),
        1,
        "is the same file as the output",
    );
    expect(
        &c,
        &adapt(&c, "iso:0.3", &["--report", &out]),
        1,
        "is the same file as the output",
    );
    let j = c.p("s.json");
    expect(
        &c,
        &stats(&mesh("cube"), "iso:0.3", &["--json", &j, "--vtu", &j]),
        1,
        "is the same file as the output",
    );
    assert!(!Path::new(&out).exists() && !Path::new(&j).exists());
}

#[test]
fn a_failed_run_keeps_the_old_output() {
    let c = Case::new();
    let out = c.file("out.msh", "old contents");
    expect(
        &c,
        &adapt(&c, "iso:0.3", &["--vtu", "/no/such/dir/v.vtu"]),
        1,
        "/no/such/dir/v.vtu",
    );
    assert_eq!(std::fs::read_to_string(out).unwrap(), "old contents");
}

#[test]
fn output_paths_are_checked_before_the_work() {
    let c = Case::new();
    let o = expect(
        &c,
        &adapt(&c, "iso:0.3", &["--report", "/no/such/dir/r.json"]),
        1,
        "its directory /no/such/dir is not usable",
    );
    // Refused before the mesh was even classified.
    assert!(!text(&o).contains("classified:"), "{}", text(&o));
    let mut a = adapt(&c, "iso:0.3", &[]);
    a[8] = c.p("out.stl");
    let o = expect(&c, &a, 1, "unknown output format `.stl`");
    assert!(!text(&o).contains("classified:"), "{}", text(&o));
}

/// Start `args`, wait until its first temporary exists, send `signal`, and check that the
/// run died by it (or finished), leaving the old output whole or a complete new one, and no
/// temporary.
fn interrupt(signal: &str, code: i32) {
    let c = Case::new();
    let out = c.file("out.msh", "old contents");
    let a = adapt(&c, "iso:0.04", &["--report", &c.p("r.json")]);
    let mut child = cmd(&a)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    while c.leftovers().is_empty() && child.try_wait().unwrap().is_none() {
        std::thread::yield_now();
    }
    Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    assert!(c.leftovers().is_empty(), "left: {:?}", c.leftovers());
    let now = std::fs::read_to_string(&out).unwrap();
    if status.code() == Some(code) {
        let whole = now == "old contents" && !Path::new(&c.p("r.json")).exists();
        let done = now.starts_with("$MeshFormat") && Path::new(&c.p("r.json")).exists();
        assert!(whole || done, "a half-written set of outputs");
    } else {
        // It finished before the signal arrived: then everything was written.
        assert!(now.starts_with("$MeshFormat"), "{status:?}");
    }
}

#[test]
fn sigint_leaves_no_temporary_and_the_old_output() {
    interrupt("-INT", 130);
}

#[test]
fn sigterm_leaves_no_temporary_and_the_old_output() {
    interrupt("-TERM", 143);
}

#[test]
fn symlink_output_is_written_through() {
    let c = Case::new();
    let target = c.file("real.msh", "old");
    std::os::unix::fs::symlink(&target, c.p("link.msh")).unwrap();
    let mut a = adapt(&c, "iso:0.5", &[]);
    a[8] = c.p("link.msh");
    expect(&c, &a, 0, "wrote");
    let link = PathBuf::from(c.p("link.msh"));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&target)
        .unwrap()
        .starts_with("$MeshFormat"));
}

#[test]
fn character_device_output_is_written_in_place() {
    use std::os::unix::fs::FileTypeExt;
    let c = Case::new();
    let a = args(&[
        "check",
        "--model",
        &model("cube"),
        "--mesh",
        &mesh("cube"),
        "--json",
        "/dev/null",
    ]);
    expect(&c, &a, 0, "check passed");
    // A mesh output's format comes from its extension: `-o /dev/null` is refused, and the
    // device is left as it is.
    let mut a = adapt(&c, "iso:0.5", &[]);
    a[8] = "/dev/null".into();
    expect(&c, &a, 1, "unknown output format");
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
}

#[test]
fn stdout_as_an_output_on_a_pipe() {
    let c = Case::new();
    let a = stats(&mesh("cube"), "iso:0.3", &["--json", "/dev/stdout"]);
    let o = expect(&c, &a, 0, "\"in_band\"");
    assert!(String::from_utf8_lossy(&o.stdout).contains("tetrahedra"));
}

#[test]
fn output_name_at_the_length_limit() {
    let c = Case::new();
    let name = format!("{}.msh", "n".repeat(251));
    let mut a = adapt(&c, "iso:0.5", &[]);
    a[8] = c.p(&name);
    expect(&c, &a, 0, "wrote");
    assert!(Path::new(&c.p(&name)).exists());
}

// --------------------------------------------------------------------------- minor

#[test]
fn option_values_out_of_range_are_usage_errors() {
    let c = Case::new();
    for (extra, want) in [
        (&["--alpha", "3"][..], "alpha = 3 is outside"),
        (&["--l-low=-1"][..], "positive finite"),
        (&["--threads", "0"][..], "--threads must be at least 1"),
        (&["--max-iterations", "0"][..], "--max-iterations must be"),
        (&["--max-tets", "0"][..], "--max-tets must be at least 1"),
        (&["--tol=-1"][..], "--tol -1 must be a positive number"),
    ] {
        expect(&c, &adapt(&c, "iso:0.3", extra), 2, want);
    }
    expect(
        &c,
        &stats(&mesh("cube"), "iso:1", &["--l-low", "2", "--l-up", "1"]),
        2,
        "must satisfy 0 < l_low < l_up",
    );
    // What clap itself refuses has the same status.
    expect(&c, &args(&["stats"]), 2, "--mesh");
}

#[test]
fn non_utf8_bytes_are_an_error() {
    let c = Case::new();
    let mut bytes = TINY41.as_bytes().to_vec();
    let at = bytes.windows(5).position(|w| w == b"0 1 0").unwrap();
    bytes[at + 2] = 0xff;
    let p = c.file("bin.msh", &bytes);
    expect(
        &c,
        &stats(&p, "iso:1", &[]),
        1,
        "byte 0xff is not text (UTF-8)",
    );
    let mut medit = TINY_MEDIT.as_bytes().to_vec();
    medit.splice(0..0, [0xc3u8, 0x28, b'\n']);
    let p = c.file("bin.mesh", &medit);
    expect(&c, &stats(&p, "iso:1", &[]), 1, "bin.mesh:1: byte 0xc3");
}

#[test]
fn medit_comment_lines_are_read() {
    let c = Case::new();
    let body = format!("# written by hand\n{}", TINY_MEDIT)
        .replace("Vertices\n4\n", "Vertices # four\n4\n# x y z ref\n");
    let p = c.file("comments.mesh", body);
    expect(&c, &stats(&p, "iso:1", &[]), 0, "tets");
}

#[test]
fn adapt_validates_before_classifying() {
    let c = Case::new();
    let mut m = common::read("models/cube/cube.msh").mesh;
    let t = TetId(5);
    let (tv, r) = (m.tet(t), m.tet_region(t));
    m.add_tet(tv, r);
    m.clear_classification();
    let p = c.mesh("dup.msh", &m);
    let mut a = adapt(&c, "iso:0.3", &[]);
    a[4] = p;
    let o = expect(&c, &a, 1, "duplicates tet");
    assert!(text(&o).contains("dup.msh: invalid mesh"), "{}", text(&o));
}

#[test]
fn huge_coordinates_name_the_file_and_the_vertex() {
    let c = Case::new();
    let p = c.file("far.msh", TINY41.replace("0 1 0\n", "0 1e300 0\n"));
    expect(
        &c,
        &stats(&p, "iso:1", &[]),
        1,
        "far.msh:13: node 3 has a coordinate beyond ±1e100",
    );
    let p = c.file("far.mesh", TINY_MEDIT.replace("0 1 0 0", "0 -1e300 0 0"));
    expect(
        &c,
        &stats(&p, "iso:1", &[]),
        1,
        "vertex 3 has a coordinate beyond ±1e100",
    );
}

#[test]
fn split_embedded_on_a_model_without_embedded_faces() {
    let c = Case::new();
    let a = args(&[
        "classify",
        "--model",
        &model("cube"),
        "--mesh",
        &mesh("cube"),
        "-o",
        &c.p("c.msh"),
        "--split-embedded",
    ]);
    expect(&c, &a, 1, "has no face embedded in a solid");
    assert!(!Path::new(&c.p("c.msh")).exists());
}

/// The cube's mesh with every vertex moved by `f`.
fn moved_cube(f: impl Fn(glam::DVec3) -> glam::DVec3) -> Mesh {
    let mut m = common::read("models/cube/cube.msh").mesh;
    for v in m.verts().collect::<Vec<_>>() {
        m.set_coord(v, f(m.coord(v)));
    }
    m
}

#[test]
fn a_mesh_in_other_units_or_placed_elsewhere_gets_both_boxes_and_the_likely_cause() {
    let c = Case::new();
    let cases: [(&str, Mesh, &str); 3] = [
        (
            "metres.msh",
            moved_cube(|x| x * 1e-3),
            "the model is 1e3 times the other's size: the two are likely in different length \
             units (for example the model in mm, the mesh in m)",
        ),
        (
            "inches.msh",
            moved_cube(|x| x / 25.4),
            "likely the model in mm, the mesh in inches",
        ),
        (
            "shifted.msh",
            moved_cube(|x| x + glam::DVec3::new(5.0, 0.0, 0.0)),
            "the two are the same size but the mesh's centre is (5.0000e0, 0.0000e0, \
             0.0000e0) away from the model's",
        ),
    ];
    for (name, m, cause) in cases {
        let p = c.mesh(name, &m);
        let mut a = adapt(&c, "iso:0.2", &[]);
        a[4] = p.clone();
        let o = expect(&c, &a, 1, cause);
        let t = text(&o);
        assert!(
            t.contains("mesh bounding box [") && t.contains(", model's [") && t.contains(name),
            "{t}"
        );
        assert!(!Path::new(&c.p("out.msh")).exists());
    }
}

#[test]
fn a_chord_across_a_split_hole_is_refused_naming_its_faces_length_and_the_remedy() {
    // Gmsh's default mesh of the pump spans each half of its small split holes by one chord
    // that both halves' triangles share (issue 22 item 4): refused, with what to do.
    let c = Case::new();
    let a = args(&[
        "adapt",
        "--model",
        &repo("models/realcad/918_pump_carter_sup_21_03_2006.stp")
            .display()
            .to_string(),
        "--mesh",
        &repo("models/realcad/pump_default.msh")
            .display()
            .to_string(),
        "--metric",
        "iso:20",
        "-o",
        &c.p("out.msh"),
    ]);
    let o = expect(&c, &a, 1, "MeshSizeFromCurvature");
    let t = text(&o);
    assert!(
        t.contains(": model faces [") && t.contains(" long: ") && t.contains("small hole"),
        "{t}"
    );
    assert!(!Path::new(&c.p("out.msh")).exists());
}
