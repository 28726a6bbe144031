#!/usr/bin/env bash
# Seed the fuzz corpora from the repository's own files: models/ and tests/data as they are,
# each also converted by the cadapt binary into the formats it writes (Medit .mesh, VTU),
# plus small hand-written .sol files. Usage: bash fuzz/seed.sh PATH/TO/cadapt
set -euo pipefail
shopt -s nullglob
cd "$(dirname "$0")/.."
bin=${1:-target/debug/cadapt}
c=fuzz/corpus
mkdir -p $c/msh41_ascii $c/msh41_binary $c/msh22 $c/medit_mesh $c/medit_sol $c/vtu $c/node_data $c/meshb $c/solb
cp tests/data/cube_coarse_41.msh tests/data/cube_coarse_metric_41.msh $c/msh41_ascii/
cp tests/data/cube_coarse_bin41.msh tests/data/cube_coarse_metric_bin41.msh $c/msh41_binary/
cp tests/data/cube_coarse_22.msh $c/msh22/
cp tests/data/cube_coarse_metric_41.msh tests/data/cube_coarse_metric_bin41.msh $c/node_data/
for m in models/*/*.msh; do
  name=$(basename "$m" .msh)
  cp "$m" $c/msh41_ascii/
  cads=("$(dirname "$m")"/*.brep "$(dirname "$m")"/*.step)
  cad=${cads[0]}
  "$bin" classify --model "$cad" --mesh "$m" -o $c/medit_mesh/$name.mesh >/dev/null 2>&1 || true
  "$bin" classify --model "$cad" --mesh "$m" -o $c/msh41_binary/$name.msh --binary >/dev/null 2>&1 || true
  "$bin" stats --mesh "$m" --metric iso:0.2 --vtu $c/vtu/$name.vtu >/dev/null 2>&1 || true
  "$bin" stats --mesh "$m" --metric iso:0.2 --vtu $c/vtu/$name-zlib.vtu --vtu-format zlib >/dev/null 2>&1 || true
  "$bin" classify --model "$cad" --mesh "$m" -o $c/meshb/$name.meshb >/dev/null 2>&1 || true
  "$bin" stats --mesh "$m" --metric iso:0.2 --write-sol $c/solb/$name.solb >/dev/null 2>&1 || true
done
# Small files, so that mutations run fast.
printf '$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n$Elements\n1 1 1 1\n3 1 4 1\n1 1 2 3 4\n$EndElements\n$NodeData\n1\n"metric"\n1\n0.0\n3\n0\n1\n4\n1 0.5\n2 0.5\n3 0.5\n4 0.5\n$EndNodeData\n' > $c/msh41_ascii/tiny.msh
cp $c/msh41_ascii/tiny.msh $c/node_data/tiny.msh
printf '$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n$Elements\n2\n1 2 2 1 1 1 2 3\n2 4 2 1 1 1 2 3 4\n$EndElements\n' > $c/msh22/tiny.msh
printf 'MeshVersionFormatted 2\nDimension 3\n# a comment\nVertices\n4\n0 0 0 0\n1 0 0 0\n0 1 0 0\n0 0 1 0\nTriangles\n1\n1 2 3 1\nTetrahedra\n1\n1 2 3 4 1\nEnd\n' > $c/medit_mesh/tiny.mesh
printf 'MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n4\n1 1\n0.1\n0.2\n0.3\n0.4\nEnd\n' > $c/medit_sol/scalar.sol
printf 'MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n2\n2 3 1\n1 0 1 0 0 1 0.5\n4 1 4 0 0 4 0.5\nEnd\n' > $c/medit_sol/tensor.sol
# Longer .sol files of both types, with several solutions per vertex and comments.
python3 - "$c/medit_sol" <<'PY'
import sys, random
random.seed(1)
d = sys.argv[1]
n = 60
with open(f"{d}/many.sol", "w") as f:
    f.write(f"MeshVersionFormatted 2\n# sizes and tensors\nDimension 3\nSolAtVertices\n{n}\n3 1 3 2\n")
    for _ in range(n):
        h = random.uniform(0.01, 1)
        f.write(f"{h} {1/h/h} 0 {1/h/h} 0 0 {1/h/h} 1 2 3\n")
    f.write("End\n")
with open(f"{d}/tensors.sol", "w") as f:
    f.write(f"MeshVersionFormatted 2\nDimension 3\nSolAtVertices\n{n}\n1 3\n")
    for _ in range(n):
        f.write(f"{random.uniform(1,100):.17g} 0.5 {random.uniform(1,100):.17g} 0 0.25 {random.uniform(1,100):.17g}\n")
    f.write("End\n")
PY
echo "seeded: $(find $c -type f | wc -l) files"
