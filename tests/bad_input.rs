//! A catalogue of bad inputs: each is a named case with the message it must produce. None
//! may panic; every error names the file and, where it applies, the line or byte.

mod common;

use cadapt::io::{self, Location};
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, body: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

/// Read `body` as a mesh file named `name`; the error text must contain every `want`.
fn expect_mesh_error(name: &str, body: &[u8], want: &[&str]) -> io::IoError {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), name, body);
    let e = io::read_mesh(&p).expect_err("bad input must be refused");
    let text = e.to_string();
    assert!(text.contains(name), "message must name the file: {text}");
    for w in want {
        assert!(text.contains(w), "expected `{w}` in: {text}");
    }
    e
}

const TINY41: &str = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n\
$Elements\n1 1 1 1\n3 1 4 1\n1 1 2 3 4\n$EndElements\n";

#[test]
fn tiny_valid_file_reads() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "tiny.msh", TINY41.as_bytes());
    let f = io::read_mesh(&p).unwrap();
    assert_eq!(f.mesh.n_tets(), 1);
}

#[test]
fn missing_file() {
    let e = io::read_mesh(Path::new("/nonexistent/dir/none.msh")).unwrap_err();
    assert!(e.to_string().contains("none.msh") && e.fault.contains("cannot read"));
}

#[test]
fn unknown_extension() {
    expect_mesh_error("mesh.stl", b"solid x", &["unknown mesh format"]);
}

#[test]
fn not_an_msh_file() {
    expect_mesh_error("junk.msh", b"hello world\n", &["not a Gmsh MSH file"]);
}

#[test]
fn unsupported_version() {
    expect_mesh_error(
        "v3.msh",
        b"$MeshFormat\n3.0 0 8\n$EndMeshFormat\n",
        &["version 3.0 is not supported"],
    );
}

#[test]
fn truncated_ascii_file_names_the_line() {
    let cut = &TINY41.as_bytes()[..TINY41.find("0 1 0\n").unwrap()];
    let e = expect_mesh_error("cut.msh", cut, &["unexpected end of file", "truncated"]);
    assert!(matches!(e.location, Some(Location::Line(_))));
}

#[test]
fn truncated_binary_file_names_the_byte() {
    let full = std::fs::read(common::repo("tests/data/cube_coarse_bin41.msh")).unwrap();
    let e = expect_mesh_error(
        "cut_bin.msh",
        &full[..full.len() / 2],
        &["byte", "truncated"],
    );
    assert!(matches!(e.location, Some(Location::Byte(_))));
}

#[test]
fn wrong_node_count() {
    let body = TINY41.replace("$Nodes\n1 4 1 4", "$Nodes\n1 5 1 5");
    expect_mesh_error("count.msh", body.as_bytes(), &["announces 5 nodes", ":"]);
}

#[test]
fn node_index_out_of_range() {
    let body = TINY41.replace("1 1 2 3 4\n$EndElements", "1 1 2 3 99\n$EndElements");
    expect_mesh_error(
        "range.msh",
        body.as_bytes(),
        &["node tag 99 is not defined"],
    );
}

#[test]
fn unknown_element_type() {
    let body = TINY41.replace("3 1 4 1\n1 1 2 3 4", "3 1 5 1\n1 1 2 3 4");
    expect_mesh_error(
        "hex.msh",
        body.as_bytes(),
        &["element type 5", "not supported"],
    );
}

#[test]
fn surface_only_mesh() {
    let body = TINY41.replace("3 1 0 4", "2 1 0 4").replace(
        "$Elements\n1 1 1 1\n3 1 4 1\n1 1 2 3 4",
        "$Elements\n1 1 1 1\n2 1 2 1\n1 1 2 3",
    );
    expect_mesh_error("surf.msh", body.as_bytes(), &["no tetrahedra"]);
}

#[test]
fn nan_coordinate() {
    let body = TINY41.replace("1 0 0\n0 1 0", "nan 0 0\n0 1 0");
    expect_mesh_error("nan.msh", body.as_bytes(), &["non-finite coordinate"]);
}

#[test]
fn repeated_node_in_element() {
    let body = TINY41.replace("1 1 2 3 4\n$End", "1 1 2 2 4\n$End");
    expect_mesh_error("rep.msh", body.as_bytes(), &["repeats a node"]);
}

#[test]
fn duplicate_node_tag() {
    let body = TINY41.replace("1\n2\n3\n4\n0 0 0", "1\n2\n3\n3\n0 0 0");
    expect_mesh_error("dup.msh", body.as_bytes(), &["node tag 3 is defined twice"]);
}

#[test]
fn huge_count_does_not_allocate() {
    let body = TINY41.replace("$Nodes\n1 4 1 4", "$Nodes\n1 99999999999999 1 4");
    expect_mesh_error(
        "huge.msh",
        body.as_bytes(),
        &["larger than the file can hold"],
    );
}

const TINY_MEDIT: &str = "MeshVersionFormatted 2\nDimension 3\nVertices\n4\n0 0 0 0\n1 0 0 0\n\
0 1 0 0\n0 0 1 0\nTetrahedra\n1\n1 2 3 4 1\nEnd\n";

#[test]
fn medit_index_out_of_range() {
    let body = TINY_MEDIT.replace("1 2 3 4 1", "1 2 3 7 1");
    expect_mesh_error(
        "bad.mesh",
        body.as_bytes(),
        &["vertex index 7 is out of range 1..4"],
    );
}

#[test]
fn medit_2d() {
    let body = TINY_MEDIT.replace("Dimension 3", "Dimension 2");
    expect_mesh_error("flat.mesh", body.as_bytes(), &["dimension 2"]);
}

#[test]
fn medit_hexahedra() {
    let body = TINY_MEDIT.replace("Tetrahedra\n1\n1 2 3 4 1", "Hexahedra\n0");
    expect_mesh_error(
        "hex.mesh",
        body.as_bytes(),
        &["`Hexahedra` is not supported"],
    );
}

#[test]
fn medit_unknown_keyword() {
    let body = TINY_MEDIT.replace("Tetrahedra", "Tetraeder");
    expect_mesh_error(
        "kw.mesh",
        body.as_bytes(),
        &["unknown Medit keyword `Tetraeder`"],
    );
}

fn metric_error(sol: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let mp = write(dir.path(), "m.mesh", TINY_MEDIT.as_bytes());
    let sp = write(dir.path(), "m.sol", sol.as_bytes());
    let f = io::read_mesh(&mp).unwrap();
    let e = match cadapt::metric::load_metric(sp.to_str().unwrap(), &mp, &f) {
        Ok(src) => src.vertex_metrics(&f.mesh).err().map(|e| e.to_string()),
        Err(e) => Some(e.to_string()),
    };
    let e = e.expect("bad metric must be refused");
    assert!(e.contains("m.sol"), "must name the file: {e}");
    e
}

#[test]
fn sol_not_spd_names_the_vertex() {
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 3\n\
1 0 1 0 0 1\n1 0 1 0 0 1\n1 0 -1 0 0 1\n1 0 1 0 0 1\nEnd\n",
    );
    assert!(
        e.contains("vertex 3") && e.contains("not positive definite"),
        "{e}"
    );
}

#[test]
fn sol_nan_names_the_vertex() {
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 1\n0.1\nnan\n0.1\n0.1\nEnd\n",
    );
    assert!(
        e.contains("vertex 2") && e.contains("NaN is not a positive finite"),
        "{e}"
    );
}

#[test]
fn sol_negative_size() {
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 1\n0.1\n0.1\n-2\n0.1\nEnd\n",
    );
    assert!(e.contains("vertex 3"), "{e}");
}

#[test]
fn sol_count_mismatch() {
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n3\n1 1\n0.1\n0.1\n0.1\nEnd\n",
    );
    assert!(
        e.contains("3 metric values for a mesh of 4 vertices"),
        "{e}"
    );
}

#[test]
fn sol_truncated() {
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 3\n1 0 1 0 0 1\n1 0",
    );
    assert!(e.contains("unexpected end of file"), "{e}");
}

#[test]
fn sol_vector_type_is_not_a_metric() {
    let e = metric_error("MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 2\nEnd\n");
    assert!(e.contains("type 2 is not a metric"), "{e}");
}

#[test]
fn every_prefix_of_a_real_file_fails_cleanly() {
    // Truncation anywhere is an error, never a panic; sample a few hundred cut points.
    let full = std::fs::read(common::repo("tests/data/cube_coarse_41.msh")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let step = (full.len() / 300).max(1);
    for cut in (0..full.len() - 20).step_by(step) {
        let p = write(dir.path(), "prefix.msh", &full[..cut]);
        assert!(
            io::read_mesh(&p).is_err(),
            "prefix of {cut} bytes was accepted"
        );
    }
    let full = std::fs::read(common::repo("tests/data/cube_coarse_bin41.msh")).unwrap();
    for cut in (0..full.len() - 20).step_by(step) {
        let p = write(dir.path(), "prefix.msh", &full[..cut]);
        assert!(
            io::read_mesh(&p).is_err(),
            "binary prefix of {cut} bytes was accepted"
        );
    }
}

#[test]
fn vtu_faults_are_named() {
    let good = "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid><Piece>\n\
<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n\
0 0 0 1 0 0 0 1 0 0 0 1\n</DataArray></Points>\n<Cells>\n\
<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">0 1 2 3</DataArray>\n\
<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">4</DataArray>\n\
<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">10</DataArray>\n\
</Cells></Piece></UnstructuredGrid></VTKFile>\n";
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "ok.vtu", good.as_bytes());
    assert_eq!(io::read_mesh(&p).unwrap().mesh.n_tets(), 1);
    expect_mesh_error(
        "hex.vtu",
        good.replace(">10<", ">12<").as_bytes(),
        &["VTK type 12"],
    );
    expect_mesh_error(
        "range.vtu",
        good.replace(">0 1 2 3<", ">0 1 2 9<").as_bytes(),
        &["uses point 9, but there are 4", ":6:"],
    );
    expect_mesh_error(
        "bin.vtu",
        good.replace(
            "NumberOfComponents=\"3\" format=\"ascii\"",
            "NumberOfComponents=\"3\" format=\"binary\"",
        )
        .as_bytes(),
        &["the data is shorter than its header says", ":2:"],
    );
    expect_mesh_error(
        "b64.vtu",
        good.replace(
            "NumberOfComponents=\"3\" format=\"ascii\">\n0 0 0",
            "NumberOfComponents=\"3\" format=\"binary\">\n0 0 !",
        )
        .as_bytes(),
        &["not valid base64"],
    );
    expect_mesh_error(
        "noappend.vtu",
        good.replace(
            "NumberOfComponents=\"3\" format=\"ascii\">",
            "NumberOfComponents=\"3\" format=\"appended\" offset=\"0\">",
        )
        .as_bytes(),
        &["appended, but there is no <AppendedData>"],
    );
    // A raw appended block whose header claims more bytes than the file holds.
    let mut cut = good
        .replace(
            "NumberOfComponents=\"3\" format=\"ascii\">\n0 0 0 1 0 0 0 1 0 0 0 1\n</DataArray>",
            "NumberOfComponents=\"3\" format=\"appended\" offset=\"0\"/>",
        )
        .replace("</VTKFile>\n", "<AppendedData encoding=\"raw\">\n_")
        .into_bytes();
    cut.extend_from_slice(&1000u32.to_le_bytes());
    cut.extend_from_slice(&[0u8; 16]);
    expect_mesh_error("short.vtu", &cut, &["shorter than its header says"]);
    expect_mesh_error(
        "junk.vtu",
        b"<html></html>",
        &["not a VTK UnstructuredGrid"],
    );
}

// ---------------------------------------------------------------- issue 10's reader faults

#[test]
fn msh41_second_nodes_section() {
    let body = TINY41.replace(
        "$Elements",
        "$Nodes\n1 1 9 9\n3 1 0 1\n9\n0 0 2\n$EndNodes\n$Elements",
    );
    expect_mesh_error("two.msh", body.as_bytes(), &["a second $Nodes section"]);
}

#[test]
fn medit_second_vertices_section() {
    let body = TINY_MEDIT.replace("Tetrahedra", "Vertices\n1\n0 0 2 0\nTetrahedra");
    expect_mesh_error(
        "two.mesh",
        body.as_bytes(),
        &["a second `Vertices` section"],
    );
}

#[test]
fn non_utf8_section_name_is_an_error_not_an_end() {
    let mut body = TINY41.as_bytes().to_vec();
    let at = TINY41.find("$Elements").unwrap();
    body[at + 3] = 0xfe;
    let e = expect_mesh_error("cut.msh", &body, &["byte 0xfe is not text (UTF-8)"]);
    assert_eq!(e.location, Some(Location::Line(16)));
}

#[test]
fn medit_comments_are_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let body = format!("# by hand\n{TINY_MEDIT}").replace("Tetrahedra\n", "Tetrahedra # one\n");
    let p = write(dir.path(), "c.mesh", body.as_bytes());
    assert_eq!(io::read_mesh(&p).unwrap().mesh.n_tets(), 1);
}

#[test]
fn node_data_file_with_huge_tag_counts_fails_fast() {
    let dir = tempfile::tempdir().unwrap();
    for (strings, ints, want) in [
        ("1000000000000", "3", "string tags 1000000000000"),
        ("1", "1000000000000", "integer tags 1000000000000"),
    ] {
        let body = format!(
            "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$NodeData\n{strings}\n\"m\"\n1\n0.0\n{ints}\n\
             0\n1\n1\n1 0.5\n$EndNodeData\n"
        );
        let p = write(dir.path(), "field.msh", body.as_bytes());
        let e = io::msh::read_node_data(&p).unwrap_err().to_string();
        assert!(e.contains("field.msh") && e.contains(want), "{e}");
        assert!(e.contains("larger than the file can hold"), "{e}");
    }
}

#[test]
fn reservations_are_bounded_by_the_bytes_left() {
    let data = vec![b' '; 1000];
    let c = io::Cursor::new(Path::new("x.msh"), &data);
    assert_eq!(c.capacity_for(20_000_000, 8), 125);
    assert_eq!(c.capacity_for(3, 8), 3);
}

#[test]
fn huge_coordinates_are_refused_by_every_reader() {
    let body = TINY41.replace("0 0 1\n$EndNodes", "0 0 -1e300\n$EndNodes");
    expect_mesh_error(
        "far.msh",
        body.as_bytes(),
        &["node 4 has a coordinate beyond"],
    );
    let body = TINY_MEDIT.replace("0 0 1 0\n", "0 0 1e101 0\n");
    expect_mesh_error(
        "far.mesh",
        body.as_bytes(),
        &["vertex 4 has a coordinate beyond"],
    );
}

#[test]
fn sol_with_tiny_sizes_names_the_vertex() {
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 1\n0.1\n0.1\n1e-200\n0.1\nEnd\n",
    );
    assert!(
        e.contains("vertex 3") && e.contains("outside 1e-50..1e50"),
        "{e}"
    );
    let e = metric_error(
        "MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 3\n\
1 0 1 0 0 1\n1 0 1 0 0 1\n1e-200 0 1e-200 0 0 1e-200\n1 0 1 0 0 1\nEnd\n",
    );
    assert!(e.contains("vertex 3") && e.contains("outside"), "{e}");
}

// ---------------------------------------------------------------- binary Medit

/// A valid version-2 `.meshb` of one tet, written by cadapt.
fn tiny_meshb() -> Vec<u8> {
    let m = cadapt::mesh::fixtures::one_tet();
    let mut b = Vec::new();
    io::meshb::write_to(&mut b, &m, io::medit::Refs::Entity).unwrap();
    b
}

#[test]
fn meshb_faults_are_named_with_their_byte() {
    let good = tiny_meshb();
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "ok.meshb", &good);
    assert_eq!(io::read_mesh(&p).unwrap().mesh.n_tets(), 1);
    expect_mesh_error(
        "ascii.meshb",
        b"MeshVersionFormatted 2\n",
        &["not a binary Medit file"],
    );
    let mut v = good.clone();
    v[4] = 9;
    expect_mesh_error("version.meshb", &v, &["format version 9 is not 1..4"]);
    expect_mesh_error("cut.meshb", &good[..good.len() - 30], &["truncated"]);
    // The Dimension keyword's next-keyword offset pointing backwards.
    let mut back = good.clone();
    back[12..16].copy_from_slice(&4i32.to_le_bytes());
    expect_mesh_error("loop.meshb", &back, &["backwards", "byte"]);
    // A vertex count far beyond the file.
    let mut big = good.clone();
    let at = 8 + 12 + 4 + 4; // header, Dimension keyword, Vertices code and offset
    big[at..at + 4].copy_from_slice(&i32::MAX.to_le_bytes());
    expect_mesh_error("count.meshb", &big, &["larger than the file can hold"]);
}
