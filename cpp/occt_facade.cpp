#include "occt_facade.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <limits>
#include <mutex>
#include <thread>
#include <stdexcept>
#include <string>
#include <vector>

#include <BRepAdaptor_Curve.hxx>
#include <BRepAdaptor_Surface.hxx>
#include <BRepBndLib.hxx>
#include <BRepBuilderAPI_MakeSolid.hxx>
#include <BRepBuilderAPI_MakeVertex.hxx>
#include <BRepBuilderAPI_Sewing.hxx>
#include <BRepLib.hxx>
#include <GeomAbs_SurfaceType.hxx>
#include <BRepClass3d_SolidClassifier.hxx>
#include <BRepClass_FaceClassifier.hxx>
#include <BRepExtrema_DistShapeShape.hxx>
#include <BRepGProp.hxx>
#include <BRepLProp_SLProps.hxx>
#include <BRepTools.hxx>
#include <BRepTopAdaptor_FClass2d.hxx>
#include <BRep_Builder.hxx>
#include <BRep_Tool.hxx>
#include <Bnd_Box.hxx>
#include <GProp_GProps.hxx>
#include <GeomAPI_ProjectPointOnCurve.hxx>
#include <GeomAPI_ProjectPointOnSurf.hxx>
#include <Geom2d_Curve.hxx>
#include <Geom_Curve.hxx>
#include <Geom_Surface.hxx>
#include <IFSelect_ReturnStatus.hxx>
#include <IGESControl_Reader.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <TopoDS_Compound.hxx>
#include <TopoDS_Shell.hxx>
#include <STEPControl_Reader.hxx>
#include <Standard_Failure.hxx>
#include <TopAbs.hxx>
#include <TopLoc_Location.hxx>
#include <gp_Trsf.hxx>
#include <TopExp.hxx>
#include <TopExp_Explorer.hxx>
#include <TopTools_IndexedMapOfShape.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Edge.hxx>
#include <TopoDS_Face.hxx>
#include <TopoDS_Shape.hxx>
#include <TopoDS_Solid.hxx>
#include <TopoDS_Vertex.hxx>
#include <gp_Pnt.hxx>
#include <gp_Pnt2d.hxx>
#include <gp_Vec.hxx>
#include <ElSLib.hxx>

#include "cadapt-geometry/src/occt/ffi.rs.h"

// Trim classifiers per face (see OccModel::Impl::face_class).
constexpr size_t kClassShards = 8;

struct OccModel::Impl {
  TopoDS_Shape shape;
  TopTools_IndexedMapOfShape maps[4];
  // Per face (index tag - 1): the tags of its non-degenerate boundary edges, where a
  // closest point outside the surface's trim must lie. Built once at load, read-only after.
  std::vector<std::vector<int32_t>> face_edges;
  // Per edge (index tag - 1): its bounding box enlarged by its tolerance, to skip edges
  // that cannot hold a closer boundary point.
  std::vector<Bnd_Box> edge_boxes;
  // Per face: OCCT's classifier of (u, v) points against its trim, built once (it
  // discretizes the wires' curves on the face) and only read after; points within its
  // polygons' deflection of a wire go to an exact BRepClass_FaceClassifier of their own.
  // Its Perform is const but not safe to call from two threads at once on one instance
  // (a stress test crashed inside it): each face has kClassShards classifiers, each with
  // its own lock, built when first used; a thread uses the one its id hashes to, so
  // threads projecting onto one face (a wall metric's every evaluation) rarely wait.
  struct FaceClass {
    std::unique_ptr<BRepTopAdaptor_FClass2d> c;
    std::mutex lock;
  };
  std::vector<std::unique_ptr<FaceClass[]>> face_class;
  // Per face: a grid over its parameter box that remembers, for each cell no trim curve
  // comes near, whether the cell is inside the trim, so that most queries skip the
  // classifier (whose cost grows with the wires' polygons: a B-spline-trimmed face of a
  // wing made snapping's relocation trials spend half their time in it). Built on first
  // use (see build_trim_grid); a cell's state is filled by the first query that lands in
  // it, so no query answers differently from the classifier.
  struct TrimGrid {
    std::once_flag built;
    // Cells per side; 0 when the face gets no grid (every query is classified).
    int n = 0;
    double u0 = 0.0, v0 = 0.0, du = 1.0, dv = 1.0;
    // kCellUnknown, kCellIn, kCellOut or kCellNearTrim, per cell (u major).
    std::unique_ptr<std::atomic<uint8_t>[]> cells;
    // The cell holding (u, v); nullptr without a grid or outside the parameter box.
    std::atomic<uint8_t>* cell(double u, double v) const {
      if (n <= 0) return nullptr;
      const double a = (u - u0) / du, b = (v - v0) / dv;
      if (!(a >= 0.0 && b >= 0.0 && a < n && b < n)) return nullptr;
      return &cells[static_cast<size_t>(a) * n + static_cast<size_t>(b)];
    }
  };
  std::vector<std::unique_ptr<TrimGrid>> trim_grid;
  // Per face: the diagonal of its bounding box, model units, the length scale of its
  // Newton tolerances.
  std::vector<double> face_size;
  // Per face: its parameter box (BRepTools::UVBounds walks every pcurve of its wires, a
  // quarter of a projection's cost when done per query) and its periods.
  struct FaceFrame {
    double u0, u1, v0, v1;
    bool up, vp;
    double uper, vper;
    // An elementary surface (plane, cylinder, cone, sphere, torus), whose closest point
    // ElSLib gives in closed form: then no global search of the surface is needed.
    GeomAbs_SurfaceType kind;
    // The face's surface and location, taken once: copying an OCCT handle per query is an
    // atomic reference count on an object every thread shares, which kept projections from
    // scaling over threads. `rigid`: the location keeps distances (Newton runs in the
    // surface's own frame).
    Handle(Geom_Surface) surf;
    gp_Trsf trsf, inverse;
    bool rigid;
    // For an elementary surface, its adaptor (with the location), read only for its gp
    // surface; null otherwise.
    std::unique_ptr<BRepAdaptor_Surface> elementary;
  };
  std::vector<FaceFrame> face_frame;

  const TopoDS_Shape& get(int32_t dim, int32_t tag) const {
    if (dim < 0 || dim > 3) throw std::runtime_error("entity dimension must be 0..3");
    if (tag < 1 || tag > maps[dim].Extent())
      throw std::runtime_error("no model entity of dimension " + std::to_string(dim) +
                               " with tag " + std::to_string(tag));
    return maps[dim].FindKey(tag);
  }
};

OccModel::OccModel(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
OccModel::~OccModel() = default;

namespace {

const TopAbs_ShapeEnum kKinds[4] = {TopAbs_VERTEX, TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID};

// Reading STEP and IGES goes through process-global settings (Interface_Static): serialize.
std::mutex& load_mutex() {
  static std::mutex m;
  return m;
}

[[noreturn]] void rethrow_occ(const Standard_Failure& e) {
  const char* msg = e.GetMessageString();
  std::string s = (msg && *msg) ? msg : "unspecified failure";
  throw std::runtime_error(std::string("OCCT ") + e.DynamicType()->Name() + ": " + s);
}

template <typename F>
auto guard(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Standard_Failure& e) {
    rethrow_occ(e);
  } catch (const std::exception&) {
    throw;
  } catch (...) {
    throw std::runtime_error("unknown C++ exception in the OCCT facade");
  }
}

bool ends_with(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  std::string tail = s.substr(s.size() - suffix.size());
  std::transform(tail.begin(), tail.end(), tail.begin(), ::tolower);
  return tail == suffix;
}

// Whether the file starts (within its first lines) with OCCT's BREP header.
bool has_brep_header(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open the file");
  std::string line;
  for (int i = 0; i < 4 && std::getline(in, line); ++i)
    if (line.find("CASCADE Topology") != std::string::npos) return true;
  return false;
}

// IGES holds trimmed faces without shared topology: sew them, and make a solid of every
// closed shell, so the model has edges shared between faces and regions to mesh.
TopoDS_Shape sew_into_solids(const TopoDS_Shape& faces) {
  Bnd_Box b;
  BRepBndLib::Add(faces, b);
  double x0, y0, z0, x1, y1, z1;
  b.Get(x0, y0, z0, x1, y1, z1);
  double size = std::sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0) + (z1 - z0) * (z1 - z0));
  BRepBuilderAPI_Sewing sew(1e-6 * size);
  sew.Add(faces);
  sew.Perform();
  TopoDS_Shape sewn = sew.SewedShape();
  if (sewn.IsNull()) return faces;
  BRep_Builder builder;
  TopoDS_Compound out;
  builder.MakeCompound(out);
  bool any_solid = false;
  for (TopExp_Explorer x(sewn, TopAbs_SHELL); x.More(); x.Next()) {
    const TopoDS_Shell& shell = TopoDS::Shell(x.Current());
    if (!BRep_Tool::IsClosed(shell)) {
      builder.Add(out, shell);
      continue;
    }
    BRepBuilderAPI_MakeSolid mk(shell);
    if (!mk.IsDone()) {
      builder.Add(out, shell);
      continue;
    }
    TopoDS_Solid solid = mk.Solid();
    BRepLib::OrientClosedSolid(solid);
    builder.Add(out, solid);
    any_solid = true;
  }
  return any_solid ? TopoDS_Shape(out) : sewn;
}

TopoDS_Shape read_shape(const std::string& path) {
  std::lock_guard<std::mutex> lock(load_mutex());
  // OCCT's default printers write its trace to stdout; cadapt reports failures itself.
  Message::DefaultMessenger()->ChangePrinters().Clear();
  TopoDS_Shape shape;
  if (ends_with(path, ".brep")) {
    // BRepTools::Read prints to std::cout on a foreign file; recognise the header first.
    if (!has_brep_header(path))
      throw std::runtime_error("not a BREP file (no \"CASCADE Topology\" header)");
    BRep_Builder b;
    if (!BRepTools::Read(shape, path.c_str(), b))
      throw std::runtime_error("cannot read BREP file");
  } else if (ends_with(path, ".step") || ends_with(path, ".stp")) {
    // The reader's constructor registers the STEP parameters; setting one before that is
    // silently ignored, so a first non-manifold STEP would lose its solids.
    STEPControl_Reader r;
    if (!Interface_Static::SetIVal("read.step.nonmanifold", 1))
      throw std::runtime_error("cannot enable read.step.nonmanifold");
    if (r.ReadFile(path.c_str()) != IFSelect_RetDone)
      throw std::runtime_error("cannot read STEP file (missing or not STEP)");
    if (r.TransferRoots() == 0) throw std::runtime_error("the STEP file holds no shape");
    shape = r.OneShape();
  } else if (ends_with(path, ".igs") || ends_with(path, ".iges")) {
    IGESControl_Reader r;
    if (r.ReadFile(path.c_str()) != IFSelect_RetDone)
      throw std::runtime_error("cannot read IGES file (missing or not IGES)");
    if (r.TransferRoots() == 0) throw std::runtime_error("the IGES file holds no shape");
    shape = sew_into_solids(r.OneShape());
  } else {
    throw std::runtime_error("unknown CAD format (expected .step, .stp, .brep, .igs, .iges)");
  }
  if (shape.IsNull()) throw std::runtime_error("the file holds no shape");
  return shape;
}

gp_Pnt pnt(const OccPoint& p) { return gp_Pnt(p.x, p.y, p.z); }
OccPoint opt(const gp_Pnt& p) { return OccPoint{p.X(), p.Y(), p.Z()}; }
OccPoint ovec(const gp_Vec& v) { return OccPoint{v.X(), v.Y(), v.Z()}; }

// Move a periodic parameter onto the branch nearest the hint.
double near_branch(double x, bool periodic, double period, bool has_hint, double hint) {
  if (!periodic || !has_hint || !std::isfinite(hint)) return x;
  return x + std::round((hint - x) / period) * period;
}

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Newton iterations stop when a step moves the point by less than this many face or edge
// sizes, and a foot counts as found when the distance vector's tangential part is below
// it: well under the 1e-9 x model size that boundary vertices are held to.
constexpr double kNewtonRel = 1e-12;

// Move a periodic parameter into the face's parameter box [lo, hi] (or just below it, if
// that is nearer), where the face classifier expects it.
double into_box(double x, bool periodic, double period, double lo, double hi) {
  if (!periodic || !std::isfinite(x) || !(period > 0)) return x;
  double y = x - std::floor((x - lo) / period) * period;
  if (y > hi && (lo + period - y) < (y - hi)) y -= period;
  return y;
}

// Whether (u, v) lies in face `tag`'s trim or on its boundary, by OCCT's classifier. The
// cached classifier is about 10x faster than a BRepClass_FaceClassifier per call on faces
// with many holes (measured on the pump's planes), and as exact: it defers to one near the
// wires. Callers go through inside_trim, which skips it where the trim grid knows.
bool classify_in_trim(const OccModel::Impl& m, int32_t tag, double u, double v) {
  size_t shard = std::hash<std::thread::id>{}(std::this_thread::get_id()) % kClassShards;
  OccModel::Impl::FaceClass& fc = m.face_class[tag - 1][shard];
  std::lock_guard<std::mutex> lock(fc.lock);
  if (!fc.c) {
    const TopoDS_Face& face = TopoDS::Face(m.maps[2].FindKey(tag));
    fc.c = std::make_unique<BRepTopAdaptor_FClass2d>(face, BRep_Tool::Tolerance(face));
  }
  TopAbs_State s = fc.c->Perform(gp_Pnt2d(u, v));
  return s == TopAbs_IN || s == TopAbs_ON;
}

// States of a trim grid cell.
constexpr uint8_t kCellUnknown = 0, kCellIn = 1, kCellOut = 2, kCellNearTrim = 3;
// Cells per side of a face's trim grid.
constexpr int kTrimGridCells = 128;
// Cells around each sample of a trim curve that are marked near it, each way: a curve
// sampled every half cell passes within one cell of its samples, and the classifier's
// polygons (and its band of points it calls on the wire) lie within its deflection, well
// under a cell of a 128-cell grid; the face's and edges' tolerances widen the band.
constexpr int kTrimGridMargin = 2;

// The trim grid of face `tag` (OccModel::Impl::TrimGrid): every cell within
// kTrimGridMargin cells (plus the tolerances' reach in parameters) of a sample of a wire's
// pcurve, sampled at most half a cell apart, is near the trim; the others are unknown
// until a query classifies them. A cell no wire comes near lies wholly inside or wholly
// outside the trim, so the first query's answer holds for all of it. No grid (n = 0) when
// the parameter box is void or a pcurve is missing or the tolerance band spans a quarter
// of the grid.
void build_trim_grid(const OccModel::Impl& m, int32_t tag, OccModel::Impl::TrimGrid& g) {
  g.n = 0;
  const OccModel::Impl::FaceFrame& fr = m.face_frame[tag - 1];
  const double wu = fr.u1 - fr.u0, wv = fr.v1 - fr.v0;
  if (!(std::isfinite(wu) && std::isfinite(wv) && wu > 0.0 && wv > 0.0)) return;
  const int n = kTrimGridCells;
  const double du = wu / n, dv = wv / n;
  const TopoDS_Face& face = TopoDS::Face(m.maps[2].FindKey(tag));
  try {
    BRepAdaptor_Surface as(face, false);
    double tol = BRep_Tool::Tolerance(face);
    for (TopExp_Explorer x(face, TopAbs_EDGE); x.More(); x.Next())
      tol = std::max(tol, BRep_Tool::Tolerance(TopoDS::Edge(x.Current())));
    const double reach = std::max(as.UResolution(tol) / du, as.VResolution(tol) / dv);
    if (!std::isfinite(reach) || reach > n / 4) return;
    const int margin = kTrimGridMargin + static_cast<int>(std::ceil(reach));
    std::vector<uint8_t> near(static_cast<size_t>(n) * n, 0);
    auto mark = [&](const gp_Pnt2d& p) {
      const int i = static_cast<int>(std::floor((p.X() - fr.u0) / du));
      const int j = static_cast<int>(std::floor((p.Y() - fr.v0) / dv));
      for (int a = std::max(i - margin, 0); a <= std::min(i + margin, n - 1); ++a)
        for (int b = std::max(j - margin, 0); b <= std::min(j + margin, n - 1); ++b)
          near[static_cast<size_t>(a) * n + b] = 1;
    };
    for (TopExp_Explorer x(face, TopAbs_EDGE); x.More(); x.Next()) {
      const TopoDS_Edge& e = TopoDS::Edge(x.Current());
      double t0, t1;
      Handle(Geom2d_Curve) c = BRep_Tool::CurveOnSurface(e, face, t0, t1);
      if (c.IsNull() || !(std::isfinite(t0) && std::isfinite(t1))) return;
      // Uniform samples, doubled until consecutive ones are at most half a cell apart.
      std::vector<gp_Pnt2d> pts;
      for (int k = 64;; k *= 2) {
        pts.clear();
        double step = 0.0;
        for (int s = 0; s <= k; ++s) {
          pts.push_back(c->Value(t0 + (t1 - t0) * s / k));
          if (s > 0) {
            const gp_Pnt2d& a = pts[s - 1];
            const gp_Pnt2d& b = pts[s];
            step = std::max({step, std::abs(b.X() - a.X()) / du, std::abs(b.Y() - a.Y()) / dv});
          }
        }
        if (step <= 0.5) break;
        if (k >= (1 << 16)) return;
      }
      for (const gp_Pnt2d& p : pts) mark(p);
    }
    g.cells.reset(new std::atomic<uint8_t>[static_cast<size_t>(n) * n]);
    for (size_t k = 0; k < near.size(); ++k)
      g.cells[k].store(near[k] ? kCellNearTrim : kCellUnknown, std::memory_order_relaxed);
  } catch (const Standard_Failure&) {
    g.cells.reset();
    return;
  }
  g.u0 = fr.u0;
  g.v0 = fr.v0;
  g.du = du;
  g.dv = dv;
  g.n = n;
}

// Whether (u, v) is inside face `tag`'s trim (or on it): the classifier's answer, through
// the face's trim grid where a cell already knows it.
bool inside_trim(const OccModel::Impl& m, int32_t tag, double u, double v) {
  OccModel::Impl::TrimGrid& g = *m.trim_grid[tag - 1];
  std::call_once(g.built, [&] { build_trim_grid(m, tag, g); });
  std::atomic<uint8_t>* cell = g.cell(u, v);
  if (cell) {
    const uint8_t s = cell->load(std::memory_order_relaxed);
    if (s == kCellIn) return true;
    if (s == kCellOut) return false;
    if (s == kCellNearTrim) cell = nullptr;
  }
  const bool in = classify_in_trim(m, tag, u, v);
  if (cell) cell->store(in ? kCellIn : kCellOut, std::memory_order_relaxed);
  return in;
}

double clamp(double x, double lo, double hi) { return std::min(std::max(x, lo), hi); }

// Distance from p to box b (0 inside), model units; infinite for a void box.
double box_distance(const Bnd_Box& b, const gp_Pnt& p) {
  if (b.IsVoid()) return kInf;
  double x0, y0, z0, x1, y1, z1;
  b.Get(x0, y0, z0, x1, y1, z1);
  double dx = std::max({x0 - p.X(), 0.0, p.X() - x1});
  double dy = std::max({y0 - p.Y(), 0.0, p.Y() - y1});
  double dz = std::max({z0 - p.Z(), 0.0, p.Z() - z1});
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

// A closest-point candidate: point, parameters, distance.
struct Foot {
  gp_Pnt q;
  double u = kNan, v = kNan;
  double d = kInf;
};

// Newton's method for a foot of p on the untrimmed surface, from (u, v): minimizes |S - p|²
// with the full Hessian where it is positive definite, Gauss-Newton elsewhere, and step
// halving so the distance never grows. Non-periodic parameters stay in the surface's
// domain. Returns a foot only at a critical point (tangential residual ~0), never where it
// stopped against the domain or failed (a degenerate point): the caller then searches
// globally. About 3-6 second-derivative evaluations from a nearby start.
// `S` evaluates the surface: a Geom_Surface directly in its own frame (no adaptor, whose
// B-spline cache each new adaptor rebuilds: twice as slow per query), or an adaptor.
template <typename S>
bool newton_surface(const S& s, bool uper, bool vper, const gp_Pnt& p, double u, double v,
                    double scale, Foot& out) {
  double u1, u2, v1, v2;
  s.Bounds(u1, u2, v1, v2);
  double ulo = uper ? -kInf : u1, uhi = uper ? kInf : u2;
  double vlo = vper ? -kInf : v1, vhi = vper ? kInf : v2;
  u = clamp(u, ulo, uhi);
  v = clamp(v, vlo, vhi);
  // Each trial point's derivatives are evaluated at once, so an accepted step costs one
  // D2 and the final residual test none (a third fewer evaluations than Value then D2).
  gp_Pnt P;
  gp_Vec su, sv, suu, svv, suv;
  s.D2(u, v, P, su, sv, suu, svv, suv);
  for (int it = 0; it < 30; ++it) {
    gp_Vec r(p, P);
    double g0 = r.Dot(su), g1 = r.Dot(sv);
    double a = su.Dot(su), b = su.Dot(sv), c = sv.Dot(sv);
    double h00 = a + r.Dot(suu), h01 = b + r.Dot(suv), h11 = c + r.Dot(svv);
    double det = h00 * h11 - h01 * h01;
    if (!(h00 > 0 && det > 1e-12 * a * c)) {
      h00 = a;
      h01 = b;
      h11 = c;
      det = a * c - b * b;
    }
    if (!(det > 1e-14 * a * c) || !std::isfinite(det)) return false;
    double du = -(h11 * g0 - h01 * g1) / det;
    double dv = -(h00 * g1 - h01 * g0) / det;
    // A periodic direction is not clamped, so a near-singular system can step by many
    // periods; past about 2^52 periods Geom_BSplineSurface raises (the period is below the
    // parameter's ulp). A step of a thousand parameter ranges means nothing: Newton fails
    // and the caller searches globally. Smaller steps are taken as they are.
    if (!std::isfinite(du) || !std::isfinite(dv)) return false;
    if (uper && std::abs(du) > 1e3 * (u2 - u1)) return false;
    if (vper && std::abs(dv) > 1e3 * (v2 - v1)) return false;
    double d0 = r.Magnitude();
    double step = 1.0;
    bool moved = false;
    double un = u, vn = v;
    gp_Pnt Pn;
    gp_Vec sun, svn, suun, svvn, suvn;
    for (int k = 0; k < 12; ++k, step *= 0.5) {
      un = clamp(u + step * du, ulo, uhi);
      vn = clamp(v + step * dv, vlo, vhi);
      s.D2(un, vn, Pn, sun, svn, suun, svvn, suvn);
      if (Pn.Distance(p) <= d0) {
        moved = true;
        break;
      }
    }
    if (!moved) break;
    double move = Pn.Distance(P);
    u = un;
    v = vn;
    P = Pn;
    su = sun;
    sv = svn;
    suu = suun;
    svv = svvn;
    suv = suvn;
    if (move <= kNewtonRel * scale) break;
  }
  gp_Vec r(p, P);
  double nu = su.Magnitude(), nv = sv.Magnitude();
  if (!(nu > 0 && nv > 0)) return false;
  double tangential = std::max(std::abs(r.Dot(su)) / nu, std::abs(r.Dot(sv)) / nv);
  if (!(tangential <= 1e3 * kNewtonRel * scale)) return false;
  out.q = P;
  out.u = u;
  out.v = v;
  out.d = p.Distance(P);
  return true;
}

// A face's surface for newton_surface through its adaptor (a scaled location).
struct AdaptorEval {
  const BRepAdaptor_Surface& a;
  void Bounds(double& u1, double& u2, double& v1, double& v2) const {
    u1 = a.FirstUParameter();
    u2 = a.LastUParameter();
    v1 = a.FirstVParameter();
    v2 = a.LastVParameter();
  }
  void D2(double u, double v, gp_Pnt& P, gp_Vec& su, gp_Vec& sv, gp_Vec& suu, gp_Vec& svv,
          gp_Vec& suv) const {
    a.D2(u, v, P, su, sv, suu, svv, suv);
  }
};

// Newton's method for the foot of p on curve c within [t0, t1], from t; the same rules as
// newton_surface. Returns false unless it reached an interior critical point.
bool newton_curve(const Handle(Geom_Curve) & c, const gp_Pnt& p, double t, double t0, double t1,
                  double scale, Foot& out) {
  t = clamp(t, t0, t1);
  gp_Pnt P;
  gp_Vec d1, d2;
  for (int it = 0; it < 30; ++it) {
    c->D2(t, P, d1, d2);
    gp_Vec r(p, P);
    double g = r.Dot(d1);
    double h = d1.Dot(d1) + r.Dot(d2);
    if (!(h > 0)) h = d1.Dot(d1);
    if (!(h > 0) || !std::isfinite(h)) return false;
    double dt = -g / h, step = 1.0, d0 = r.Magnitude(), tn = t;
    bool moved = false;
    gp_Pnt Pn;
    for (int k = 0; k < 12; ++k, step *= 0.5) {
      tn = clamp(t + step * dt, t0, t1);
      Pn = c->Value(tn);
      if (Pn.Distance(p) <= d0) {
        moved = true;
        break;
      }
    }
    if (!moved) break;
    double move = Pn.Distance(P);
    t = tn;
    if (move <= kNewtonRel * scale) break;
  }
  c->D1(t, P, d1);
  double n = d1.Magnitude();
  if (!(n > 0) || t <= t0 || t >= t1) return false;
  if (!(std::abs(gp_Vec(p, P).Dot(d1)) / n <= 1e3 * kNewtonRel * scale)) return false;
  out.q = P;
  out.u = t;
  out.d = p.Distance(P);
  return true;
}

// The closest point of edge `edge` (its 3D curve within its range) to p: Newton from the
// hint when there is one, else every extremum OCCT finds, and always both ends.
Foot closest_on_edge(const TopoDS_Edge& edge, const gp_Pnt& p, bool has_hint, double ht) {
  Foot best;
  if (BRep_Tool::Degenerated(edge)) {
    TopoDS_Vertex a, b;
    TopExp::Vertices(edge, a, b);
    double t0, t1;
    BRep_Tool::Range(edge, t0, t1);
    best.q = BRep_Tool::Pnt(a);
    best.u = t0;
    best.d = p.Distance(best.q);
    return best;
  }
  double t0, t1;
  Handle(Geom_Curve) c = BRep_Tool::Curve(edge, t0, t1);
  if (c.IsNull()) throw std::runtime_error("edge has no 3D curve");
  for (double t : {t0, t1}) {
    gp_Pnt q = c->Value(t);
    if (p.Distance(q) < best.d) best = Foot{q, t, kNan, p.Distance(q)};
  }
  double scale = c->Value(t0).Distance(c->Value(0.5 * (t0 + t1))) +
                 c->Value(t1).Distance(c->Value(0.5 * (t0 + t1)));
  scale = std::max(scale, 1e-300);
  Foot f;
  if (has_hint && std::isfinite(ht) && newton_curve(c, p, ht, t0, t1, scale, f)) {
    if (f.d < best.d) best = f;
    return best;
  }
  GeomAPI_ProjectPointOnCurve proj(p, c, t0, t1);
  for (int i = 1; i <= proj.NbPoints(); ++i) {
    double d = proj.Distance(i);
    if (d < best.d) best = Foot{proj.Point(i), proj.Parameter(i), kNan, d};
  }
  return best;
}

OccProjection project_edge(const TopoDS_Edge& edge, const gp_Pnt& p, bool has_hint, double hu) {
  Foot f = closest_on_edge(edge, p, has_hint, hu);
  // On a closed curve the parameter branch follows the hint (the seam point has both ends).
  double t = f.u;
  if (!BRep_Tool::Degenerated(edge)) {
    BRepAdaptor_Curve ac(edge);
    if (ac.IsPeriodic()) t = near_branch(t, true, ac.Period(), has_hint, hu);
  }
  return OccProjection{opt(f.q), t, kNan, f.d};
}

// The (u, v) on `face` of parameter t of its boundary edge: the edge's curve on the face. A
// seam has two; take the one nearer the reference (u, v) when there is one.
bool pcurve_uv(const TopoDS_Edge& edge, const TopoDS_Face& face, double t, bool has_ref,
               double ru, double rv, double& u, double& v) {
  bool found = false;
  double best = kInf;
  for (TopAbs_Orientation o : {TopAbs_FORWARD, TopAbs_REVERSED}) {
    double a, b;
    Handle(Geom2d_Curve) c = BRep_Tool::CurveOnSurface(TopoDS::Edge(edge.Oriented(o)), face, a, b);
    if (c.IsNull()) continue;
    gp_Pnt2d q = c->Value(t);
    double d = has_ref ? q.Distance(gp_Pnt2d(ru, rv)) : 0.0;
    if (!found || d < best) {
      u = q.X();
      v = q.Y();
      best = d;
      found = true;
    }
  }
  return found;
}

// Whether `kind` is an elementary surface: a plane, cylinder, cone, sphere or torus.
bool is_elementary(GeomAbs_SurfaceType kind) {
  return kind == GeomAbs_Plane || kind == GeomAbs_Cylinder || kind == GeomAbs_Cone ||
         kind == GeomAbs_Sphere || kind == GeomAbs_Torus;
}

// The parameters of the foot of p on the elementary surface of `as` (whose location the
// adaptor applies): the start of a Newton iteration that then converges at once.
void elementary_params(const BRepAdaptor_Surface& as, const gp_Pnt& p, double& u, double& v) {
  switch (as.GetType()) {
    case GeomAbs_Plane: ElSLib::Parameters(as.Plane(), p, u, v); break;
    case GeomAbs_Cylinder: ElSLib::Parameters(as.Cylinder(), p, u, v); break;
    case GeomAbs_Cone: ElSLib::Parameters(as.Cone(), p, u, v); break;
    case GeomAbs_Sphere: ElSLib::Parameters(as.Sphere(), p, u, v); break;
    case GeomAbs_Torus: ElSLib::Parameters(as.Torus(), p, u, v); break;
    default: u = v = kNan;
  }
}

// The closest point of the trimmed face `tag` to p (see occ_project in the header).
OccProjection project_face(const OccModel::Impl& m, int32_t tag, const gp_Pnt& p, bool has_hint,
                           double hu, double hv) {
  const TopoDS_Face& face = TopoDS::Face(m.get(2, tag));
  const OccModel::Impl::FaceFrame& fr = m.face_frame[tag - 1];
  double u0 = fr.u0, u1 = fr.u1, v0 = fr.v0, v1 = fr.v1;
  bool up = fr.up, vp = fr.vp;
  double uper = fr.uper, vper = fr.vper;
  double scale = m.face_size[tag - 1];
  has_hint = has_hint && std::isfinite(hu) && std::isfinite(hv);
  // On an elementary surface the foot of the untrimmed surface comes in closed form; every
  // other critical point of the distance there (a cylinder's far side, a torus's inner
  // ones) is a saddle or a maximum, so where that foot is outside the trim the closest
  // point lies on the boundary (step 3), and no global search is needed.
  bool elementary = is_elementary(fr.kind);
  // Newton's start: the caller's hint, else on an elementary surface the closed-form foot.
  bool has_start = has_hint;
  double su = hu, sv = hv;
  if (!has_start && elementary && fr.elementary) {
    elementary_params(*fr.elementary, p, su, sv);
    has_start = std::isfinite(su) && std::isfinite(sv);
  }
  Foot best;
  // A foot of the untrimmed surface counts if it lies in the trim (or on its boundary).
  auto consider = [&](const Foot& f) {
    if (!(f.d < best.d)) return;
    double u = into_box(f.u, up, uper, u0, u1), v = into_box(f.v, vp, vper, v0, v1);
    if (inside_trim(m, tag, u, v)) best = Foot{f.q, u, v, f.d};
  };
  // 1. Newton from the hint: the usual case when snapping, one local foot.
  Foot f;
  bool newton = false;
  if (has_start) {
    // In the surface's own frame when its location is rigid (distances unchanged).
    if (fr.rigid) {
      gp_Pnt local = p.Transformed(fr.inverse);
      if (newton_surface(*fr.surf, up, vp, local, su, sv, scale, f)) {
        f.q.Transform(fr.trsf);
        consider(f);
        newton = true;
      }
    } else {
      BRepAdaptor_Surface as(face, false);
      if (newton_surface(AdaptorEval{as}, up, vp, p, su, sv, scale, f)) {
        consider(f);
        newton = true;
      }
    }
  }
  bool local_inside = std::isfinite(best.d);
  // 2. Without a hint, or when Newton's foot left the trim: every extremum of the untrimmed
  // surface in the face's parameter box, kept if inside the trim. The costly step (OCCT
  // samples the surface on a grid), hence last resort when there is a hint, and never on
  // an elementary surface whose closed-form foot Newton confirmed.
  if (!local_inside && !(elementary && newton)) {
    Handle(Geom_Surface) s = BRep_Tool::Surface(face);
    if (s.IsNull()) throw std::runtime_error("face has no surface");
    GeomAPI_ProjectPointOnSurf proj(p, s, u0, u1, v0, v1);
    for (int i = 1; i <= proj.NbPoints(); ++i) {
      Foot g;
      proj.Parameters(i, g.u, g.v);
      g.q = proj.Point(i);
      g.d = proj.Distance(i);
      consider(g);
    }
  }
  // 3. The boundary: where the closest point is when the surface's foot is outside the trim
  // or in a hole. Edges whose box is farther than the best distance so far are skipped.
  for (int32_t e : m.face_edges[tag - 1]) {
    if (box_distance(m.edge_boxes[e - 1], p) >= best.d) continue;
    const TopoDS_Edge& edge = TopoDS::Edge(m.maps[1].FindKey(e));
    Foot b = closest_on_edge(edge, p, false, 0.0);
    if (!(b.d < best.d)) continue;
    double u, v;
    bool has_ref = has_hint || std::isfinite(best.u);
    double ru = has_hint ? hu : best.u, rv = has_hint ? hv : best.v;
    if (!pcurve_uv(edge, face, b.u, has_ref, ru, rv, u, v)) continue;
    best = Foot{b.q, u, v, b.d};
  }
  if (!std::isfinite(best.d)) throw std::runtime_error("projection onto the face failed");
  double bu = near_branch(best.u, up, uper, has_hint, hu);
  double bv = near_branch(best.v, vp, vper, has_hint, hv);
  return OccProjection{opt(best.q), bu, bv, best.d};
}

// The local foot of p on the untrimmed surface of face `tag` by Newton from (hu, hv), or on
// an elementary surface from its closed-form foot: [x, y, z, u, v, distance, inside] with
// inside 1 when the foot lies in the trim; empty when Newton fails.
rust::Vec<double> surface_foot(const OccModel::Impl& m, int32_t tag, const gp_Pnt& p,
                               bool has_hint, double hu, double hv) {
  const TopoDS_Face& face = TopoDS::Face(m.get(2, tag));
  const OccModel::Impl::FaceFrame& fr = m.face_frame[tag - 1];
  double scale = m.face_size[tag - 1];
  double su = hu, sv = hv;
  bool has_start = has_hint && std::isfinite(hu) && std::isfinite(hv);
  if (is_elementary(fr.kind) && fr.elementary) {
    elementary_params(*fr.elementary, p, su, sv);
    has_start = std::isfinite(su) && std::isfinite(sv);
  }
  rust::Vec<double> out;
  if (!has_start) return out;
  Foot f;
  bool ok = false;
  if (fr.rigid) {
    gp_Pnt local = p.Transformed(fr.inverse);
    ok = newton_surface(*fr.surf, fr.up, fr.vp, local, su, sv, scale, f);
    if (ok) f.q.Transform(fr.trsf);
  } else {
    BRepAdaptor_Surface as(face, false);
    ok = newton_surface(AdaptorEval{as}, fr.up, fr.vp, p, su, sv, scale, f);
  }
  if (!ok) return out;
  double u = into_box(f.u, fr.up, fr.uper, fr.u0, fr.u1);
  double v = into_box(f.v, fr.vp, fr.vper, fr.v0, fr.v1);
  for (double c : {f.q.X(), f.q.Y(), f.q.Z(), u, v, f.d}) out.push_back(c);
  out.push_back(inside_trim(m, tag, u, v) ? 1.0 : 0.0);
  return out;
}

}  // namespace

std::unique_ptr<OccModel> occ_load(rust::Str path) {
  return guard([&] {
    auto m = std::make_unique<OccModel::Impl>();
    m->shape = read_shape(std::string(path));
    for (int d = 0; d < 4; ++d) TopExp::MapShapes(m->shape, kKinds[d], m->maps[d]);
    for (int e = 1; e <= m->maps[1].Extent(); ++e) {
      Bnd_Box b;
      const TopoDS_Edge& edge = TopoDS::Edge(m->maps[1].FindKey(e));
      if (!BRep_Tool::Degenerated(edge)) BRepBndLib::Add(edge, b);
      m->edge_boxes.push_back(b);
    }
    for (int f = 1; f <= m->maps[2].Extent(); ++f) {
      const TopoDS_Shape& face = m->maps[2].FindKey(f);
      std::vector<int32_t> edges;
      for (TopExp_Explorer x(face, TopAbs_EDGE); x.More(); x.Next()) {
        int e = m->maps[1].FindIndex(x.Current());
        if (e > 0 && !BRep_Tool::Degenerated(TopoDS::Edge(x.Current())) &&
            std::find(edges.begin(), edges.end(), e) == edges.end())
          edges.push_back(e);
      }
      m->face_edges.push_back(edges);
      Bnd_Box b;
      BRepBndLib::Add(face, b);
      double size = 0.0;
      if (!b.IsVoid()) size = std::sqrt(b.SquareExtent());
      m->face_size.push_back(size > 0 ? size : 1.0);
      m->face_class.push_back(std::make_unique<OccModel::Impl::FaceClass[]>(kClassShards));
      m->trim_grid.push_back(std::make_unique<OccModel::Impl::TrimGrid>());
      OccModel::Impl::FaceFrame fr;
      BRepTools::UVBounds(TopoDS::Face(face), fr.u0, fr.u1, fr.v0, fr.v1);
      BRepAdaptor_Surface as(TopoDS::Face(face), false);
      fr.up = as.IsUPeriodic();
      fr.vp = as.IsVPeriodic();
      fr.uper = fr.up ? as.UPeriod() : 0.0;
      fr.vper = fr.vp ? as.VPeriod() : 0.0;
      fr.kind = as.GetType();
      TopLoc_Location loc;
      fr.surf = BRep_Tool::Surface(TopoDS::Face(face), loc);
      fr.trsf = loc.Transformation();
      fr.inverse = fr.trsf.Inverted();
      fr.rigid = !fr.surf.IsNull() && std::abs(fr.trsf.ScaleFactor() - 1.0) < 1e-12;
      if (is_elementary(fr.kind))
        fr.elementary = std::make_unique<BRepAdaptor_Surface>(TopoDS::Face(face), false);
      m->face_frame.push_back(std::move(fr));
    }
    return std::make_unique<OccModel>(std::move(m));
  });
}

int32_t occ_count(const OccModel& model, int32_t dim) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    if (dim < 0 || dim > 3) throw std::runtime_error("entity dimension must be 0..3");
    return (int32_t)m.maps[dim].Extent();
  });
}

rust::Vec<int32_t> occ_adjacent(const OccModel& model, int32_t dim, int32_t tag, int32_t to_dim) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    rust::Vec<int32_t> out;
    if (to_dim < 0 || to_dim > 3 || to_dim == dim) return out;
    if (to_dim < dim) {
      TopTools_IndexedMapOfShape sub;
      TopExp::MapShapes(s, kKinds[to_dim], sub);
      for (int i = 1; i <= sub.Extent(); ++i) {
        int k = m.maps[to_dim].FindIndex(sub(i));
        if (k > 0) out.push_back(k);
      }
    } else {
      for (int k = 1; k <= m.maps[to_dim].Extent(); ++k) {
        TopTools_IndexedMapOfShape sub;
        TopExp::MapShapes(m.maps[to_dim](k), kKinds[dim], sub);
        if (sub.Contains(s)) out.push_back(k);
      }
    }
    std::sort(out.begin(), out.end());
    return out;
  });
}

rust::Vec<double> occ_bbox(const OccModel& model, int32_t dim, int32_t tag) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    rust::Vec<double> out;
    if (dim == 0) {
      gp_Pnt p = BRep_Tool::Pnt(TopoDS::Vertex(s));
      for (double x : {p.X(), p.Y(), p.Z(), p.X(), p.Y(), p.Z()}) out.push_back(x);
      return out;
    }
    Bnd_Box b;
    BRepBndLib::AddOptimal(s, b, false, false);
    if (b.IsVoid()) throw std::runtime_error("empty bounding box");
    double x0, y0, z0, x1, y1, z1;
    b.Get(x0, y0, z0, x1, y1, z1);
    for (double x : {x0, y0, z0, x1, y1, z1}) out.push_back(x);
    return out;
  });
}

bool occ_is_degenerate(const OccModel& model, int32_t edge) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    return (bool)BRep_Tool::Degenerated(TopoDS::Edge(m.get(1, edge)));
  });
}

rust::Vec<double> occ_range(const OccModel& model, int32_t dim, int32_t tag) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    rust::Vec<double> out;
    if (dim == 1) {
      double t0, t1;
      BRep_Tool::Range(TopoDS::Edge(s), t0, t1);
      for (double x : {t0, t1, 0.0, 0.0}) out.push_back(x);
    } else if (dim == 2) {
      double u0, u1, v0, v1;
      BRepTools::UVBounds(TopoDS::Face(s), u0, u1, v0, v1);
      for (double x : {u0, u1, v0, v1}) out.push_back(x);
    } else {
      throw std::runtime_error("parameter ranges exist on edges and faces only");
    }
    return out;
  });
}

rust::Vec<double> occ_period(const OccModel& model, int32_t dim, int32_t tag) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    rust::Vec<double> out;
    if (dim == 1) {
      const TopoDS_Edge& e = TopoDS::Edge(s);
      double p = 0.0;
      if (!BRep_Tool::Degenerated(e)) {
        BRepAdaptor_Curve c(e);
        if (c.IsPeriodic()) p = c.Period();
      }
      out.push_back(p);
      out.push_back(0.0);
    } else if (dim == 2) {
      BRepAdaptor_Surface a(TopoDS::Face(s), false);
      out.push_back(a.IsUPeriodic() ? a.UPeriod() : 0.0);
      out.push_back(a.IsVPeriodic() ? a.VPeriod() : 0.0);
    } else {
      out.push_back(0.0);
      out.push_back(0.0);
    }
    return out;
  });
}

OccEval occ_eval(const OccModel& model, int32_t dim, int32_t tag, double u, double v) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    OccPoint zero{0, 0, 0};
    if (dim == 0) return OccEval{opt(BRep_Tool::Pnt(TopoDS::Vertex(s))), zero, zero};
    if (dim == 1) {
      const TopoDS_Edge& e = TopoDS::Edge(s);
      if (BRep_Tool::Degenerated(e)) {
        TopoDS_Vertex a, b;
        TopExp::Vertices(e, a, b);
        return OccEval{opt(BRep_Tool::Pnt(a)), zero, zero};
      }
      BRepAdaptor_Curve c(e);
      gp_Pnt p;
      gp_Vec d;
      c.D1(u, p, d);
      return OccEval{opt(p), ovec(d), zero};
    }
    if (dim == 2) {
      BRepAdaptor_Surface a(TopoDS::Face(s), false);
      gp_Pnt p;
      gp_Vec du, dv;
      a.D1(u, v, p, du, dv);
      return OccEval{opt(p), ovec(du), ovec(dv)};
    }
    throw std::runtime_error("a region has no parametrization");
  });
}

OccPoint occ_normal(const OccModel& model, int32_t face, double u, double v, int32_t solid) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Face& f = TopoDS::Face(m.get(2, face));
    BRepAdaptor_Surface a(f, false);
    gp_Pnt p;
    gp_Vec du, dv;
    a.D1(u, v, p, du, dv);
    gp_Vec n = du.Crossed(dv);
    // Where the normal vanishes OCCT raises gp_VectorWithNullMagnitude, which guard() turns
    // into an error for Rust.
    n.Normalize();
    TopAbs_Orientation o = f.Orientation();
    if (solid > 0) {
      const TopoDS_Shape& so = m.get(3, solid);
      bool found = false;
      for (TopExp_Explorer x(so, TopAbs_FACE); x.More(); x.Next()) {
        if (x.Current().IsSame(f)) {
          o = x.Current().Orientation();
          found = true;
          break;
        }
      }
      if (!found) throw std::runtime_error("the face does not bound that solid");
    }
    if (o == TopAbs_REVERSED) n.Reverse();
    return ovec(n);
  });
}

OccProjection occ_project(const OccModel& model, int32_t dim, int32_t tag, OccPoint x,
                          bool has_hint, double hu, double hv) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    gp_Pnt p = pnt(x);
    double nan = std::numeric_limits<double>::quiet_NaN();
    if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z))
      throw std::runtime_error("cannot project a non-finite point");
    if (dim == 0) {
      gp_Pnt q = BRep_Tool::Pnt(TopoDS::Vertex(s));
      return OccProjection{opt(q), nan, nan, p.Distance(q)};
    }
    if (dim == 1) return project_edge(TopoDS::Edge(s), p, has_hint, hu);
    if (dim == 2) return project_face(m, tag, p, has_hint, hu, hv);
    BRepClass3d_SolidClassifier c(s, p, 1e-9);
    if (c.State() == TopAbs_IN || c.State() == TopAbs_ON) return OccProjection{x, nan, nan, 0.0};
    BRepExtrema_DistShapeShape dss(BRepBuilderAPI_MakeVertex(p).Vertex(), s);
    if (!dss.IsDone() || dss.NbSolution() < 1)
      throw std::runtime_error("projection onto the solid failed");
    return OccProjection{opt(dss.PointOnShape2(1)), nan, nan, dss.Value()};
  });
}

rust::Vec<double> occ_reparam(const OccModel& model, int32_t edge, double t, int32_t face,
                              bool has_hint, double hu, double hv) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    TopoDS_Edge e = TopoDS::Edge(m.get(1, edge));
    const TopoDS_Face& f = TopoDS::Face(m.get(2, face));
    std::vector<gp_Pnt2d> cands;
    for (TopAbs_Orientation o : {TopAbs_FORWARD, TopAbs_REVERSED}) {
      double a, b;
      Handle(Geom2d_Curve) c = BRep_Tool::CurveOnSurface(TopoDS::Edge(e.Oriented(o)), f, a, b);
      if (!c.IsNull()) cands.push_back(c->Value(t));
    }
    if (cands.empty()) throw std::runtime_error("the edge does not bound the face");
    gp_Pnt2d best = cands[0];
    if (has_hint && cands.size() > 1) {
      gp_Pnt2d h(hu, hv);
      for (const auto& c : cands)
        if (c.Distance(h) < best.Distance(h)) best = c;
    }
    rust::Vec<double> out;
    out.push_back(best.X());
    out.push_back(best.Y());
    return out;
  });
}

int32_t occ_classify_point(const OccModel& model, int32_t solid, OccPoint x, double tol) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    BRepClass3d_SolidClassifier c(m.get(3, solid), pnt(x), tol);
    switch (c.State()) {
      case TopAbs_IN:
        return 0;
      case TopAbs_ON:
        return 1;
      default:
        return 2;
    }
  });
}

double occ_tolerance(const OccModel& model, int32_t dim, int32_t tag) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    switch (dim) {
      case 0:
        return (double)BRep_Tool::Tolerance(TopoDS::Vertex(s));
      case 1:
        return (double)BRep_Tool::Tolerance(TopoDS::Edge(s));
      case 2:
        return (double)BRep_Tool::Tolerance(TopoDS::Face(s));
      default: {
        double t = 0.0;
        for (TopExp_Explorer x(s, TopAbs_FACE); x.More(); x.Next())
          t = std::max(t, (double)BRep_Tool::Tolerance(TopoDS::Face(x.Current())));
        return t;
      }
    }
  });
}

rust::Vec<double> occ_surface_foot(const OccModel& model, int32_t face, OccPoint x,
                                   bool has_hint, double hu, double hv) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    m.get(2, face);
    return surface_foot(m, face, gp_Pnt(x.x, x.y, x.z), has_hint, hu, hv);
  });
}

rust::Vec<double> occ_curvature_frame(const OccModel& model, int32_t face, double u, double v) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    BRepAdaptor_Surface a(TopoDS::Face(m.get(2, face)), false);
    BRepLProp_SLProps p(a, u, v, 2, 1e-9);
    // Where curvature is undefined (a sphere's pole) OCCT raises LProp_NotDefined, which
    // guard() turns into an error for Rust.
    rust::Vec<double> out;
    out.push_back(p.MinCurvature());
    out.push_back(p.MaxCurvature());
    // At an umbilic point (a sphere, a plane) every direction is principal: none given.
    if (!p.IsUmbilic()) {
      gp_Dir dmax, dmin;
      p.CurvatureDirections(dmax, dmin);
      for (const gp_Dir& d : {dmin, dmax}) {
        out.push_back(d.X());
        out.push_back(d.Y());
        out.push_back(d.Z());
      }
    }
    return out;
  });
}

double occ_volume(const OccModel& model, int32_t solid) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    GProp_GProps g;
    BRepGProp::VolumeProperties(m.get(3, solid), g);
    return (double)g.Mass();
  });
}

rust::Vec<int32_t> occ_internal(const OccModel& model, int32_t dim, int32_t tag) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    rust::Vec<int32_t> out;
    if (dim < 2) return out;
    for (TopExp_Explorer x(s, kKinds[dim - 1]); x.More(); x.Next()) {
      if (x.Current().Orientation() != TopAbs_INTERNAL) continue;
      int k = m.maps[dim - 1].FindIndex(x.Current());
      if (k > 0 && std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
    }
    std::sort(out.begin(), out.end());
    return out;
  });
}

double occ_reference_distance(const OccModel& model, int32_t dim, int32_t tag, OccPoint x) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    const TopoDS_Shape& s = m.get(dim, tag);
    if (!std::isfinite(x.x) || !std::isfinite(x.y) || !std::isfinite(x.z))
      throw std::runtime_error("cannot measure the distance of a non-finite point");
    // OCCT's general shape-to-shape distance: a route independent of occ_project's Newton,
    // classifier and boundary search, for tests that check occ_project.
    BRepExtrema_DistShapeShape dss(BRepBuilderAPI_MakeVertex(pnt(x)).Vertex(), s);
    if (!dss.IsDone() || dss.NbSolution() < 1)
      throw std::runtime_error("BRepExtrema_DistShapeShape failed");
    double d = dss.Value();
    // On a face BRepExtrema can miss the foot on the surface: on Zylkopf.stp's half
    // cylinder (face 6, z from 0.2 up) it answers 0.6 for points of the face in a band 0.01
    // high at z = 0.8 and 0 just above and below it, the distance to the bottom rim: its
    // exact face classifier puts those feet outside. So the extrema of the untrimmed surface
    // (OCCT's global search) also count where a classifier built here on the face's
    // polygonised wires (not occ_project's cached ones) puts the foot in the trim; still
    // nothing of occ_project's Newton or boundary search.
    if (dim == 2) {
      const TopoDS_Face& face = TopoDS::Face(s);
      Handle(Geom_Surface) surf = BRep_Tool::Surface(face);
      if (!surf.IsNull()) {
        double u0, u1, v0, v1;
        BRepTools::UVBounds(face, u0, u1, v0, v1);
        GeomAPI_ProjectPointOnSurf proj(pnt(x), surf, u0, u1, v0, v1);
        for (int i = 1; i <= proj.NbPoints(); ++i) {
          if (!(proj.Distance(i) < d)) continue;
          double u, v;
          proj.Parameters(i, u, v);
          BRepTopAdaptor_FClass2d c(face, BRep_Tool::Tolerance(face));
          TopAbs_State st = c.Perform(gp_Pnt2d(u, v));
          if (st == TopAbs_IN || st == TopAbs_ON) d = proj.Distance(i);
        }
      }
    }
    return d;
  });
}

rust::String occ_surface_kind(const OccModel& model, int32_t face) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    BRepAdaptor_Surface a(TopoDS::Face(m.get(2, face)), false);
    const char* name = "other";
    switch (a.GetType()) {
      case GeomAbs_Plane: name = "plane"; break;
      case GeomAbs_Cylinder: name = "cylinder"; break;
      case GeomAbs_Cone: name = "cone"; break;
      case GeomAbs_Sphere: name = "sphere"; break;
      case GeomAbs_Torus: name = "torus"; break;
      case GeomAbs_BezierSurface: name = "bezier"; break;
      case GeomAbs_BSplineSurface:
        name = (a.IsUPeriodic() || a.IsVPeriodic()) ? "periodic bspline" : "bspline";
        break;
      case GeomAbs_SurfaceOfRevolution: name = "revolution"; break;
      case GeomAbs_SurfaceOfExtrusion: name = "extrusion"; break;
      case GeomAbs_OffsetSurface: name = "offset"; break;
      default: break;
    }
    return rust::String(name);
  });
}

rust::Vec<int64_t> occ_trim_grid_check(const OccModel& model, int32_t face, int32_t n) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    m.get(2, face);
    const OccModel::Impl::FaceFrame& fr = m.face_frame[face - 1];
    const OccModel::Impl::TrimGrid& g = *m.trim_grid[face - 1];
    int64_t points = 0, known = 0, differ = 0;
    uint64_t state = 0x9E3779B97F4A7C15ull;
    auto next = [&state] {
      state ^= state << 13;
      state ^= state >> 7;
      state ^= state << 17;
      return static_cast<double>(state >> 11) / 9007199254740992.0;
    };
    std::vector<std::pair<double, double>> uv;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        uv.emplace_back(fr.u0 + (fr.u1 - fr.u0) * (i + next()) / n,
                        fr.v0 + (fr.v1 - fr.v0) * (j + next()) / n);
    for (int pass = 0; pass < 2; ++pass) {
      for (const auto& [u, v] : uv) {
        if (pass == 1) {
          if (const std::atomic<uint8_t>* cell = g.cell(u, v)) {
            const uint8_t s = cell->load();
            known += s == kCellIn || s == kCellOut;
          }
        }
        const bool fast = inside_trim(m, face, u, v);
        const bool exact = classify_in_trim(m, face, u, v);
        points += pass == 1;
        differ += fast != exact;
      }
    }
    rust::Vec<int64_t> out;
    out.push_back(points);
    out.push_back(known);
    out.push_back(differ);
    out.push_back(g.n > 0 ? 1 : 0);
    return out;
  });
}
