#include "occt_facade.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <mutex>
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
#include <BRepClass3d_SolidClassifier.hxx>
#include <BRepClass_FaceClassifier.hxx>
#include <BRepExtrema_DistShapeShape.hxx>
#include <BRepGProp.hxx>
#include <BRepLProp_SLProps.hxx>
#include <BRepTools.hxx>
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

#include "cadapt-geometry/src/occt/ffi.rs.h"

struct OccModel::Impl {
  TopoDS_Shape shape;
  TopTools_IndexedMapOfShape maps[4];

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

bool inside_trim(const TopoDS_Face& face, double u, double v, double tol) {
  BRepClass_FaceClassifier c(face, gp_Pnt2d(u, v), tol);
  TopAbs_State s = c.State();
  return s == TopAbs_IN || s == TopAbs_ON;
}

OccProjection project_edge(const TopoDS_Edge& edge, const gp_Pnt& p, bool has_hint, double hu) {
  if (BRep_Tool::Degenerated(edge)) {
    TopoDS_Vertex a, b;
    TopExp::Vertices(edge, a, b);
    gp_Pnt q = BRep_Tool::Pnt(a);
    double t0, t1;
    BRep_Tool::Range(edge, t0, t1);
    return OccProjection{opt(q), t0, std::numeric_limits<double>::quiet_NaN(), p.Distance(q)};
  }
  double t0, t1;
  Handle(Geom_Curve) c = BRep_Tool::Curve(edge, t0, t1);
  if (c.IsNull()) throw std::runtime_error("edge has no 3D curve");
  double best_t = t0, best_d = p.Distance(c->Value(t0));
  double d1 = p.Distance(c->Value(t1));
  if (d1 < best_d) {
    best_d = d1;
    best_t = t1;
  }
  GeomAPI_ProjectPointOnCurve proj(p, c, t0, t1);
  for (int i = 1; i <= proj.NbPoints(); ++i) {
    double d = proj.Distance(i);
    if (d < best_d) {
      best_d = d;
      best_t = proj.Parameter(i);
    }
  }
  // On a closed curve the parameter branch follows the hint (the seam point has both ends).
  BRepAdaptor_Curve ac(edge);
  double t = ac.IsPeriodic() ? near_branch(best_t, true, ac.Period(), has_hint, hu) : best_t;
  gp_Pnt q = c->Value(best_t);
  return OccProjection{opt(q), t, std::numeric_limits<double>::quiet_NaN(), best_d};
}

OccProjection project_face(const TopoDS_Face& face, const gp_Pnt& p, bool has_hint, double hu,
                           double hv) {
  Handle(Geom_Surface) s = BRep_Tool::Surface(face);
  if (s.IsNull()) throw std::runtime_error("face has no surface");
  double u0, u1, v0, v1;
  BRepTools::UVBounds(face, u0, u1, v0, v1);
  double tol = BRep_Tool::Tolerance(face);
  BRepAdaptor_Surface as(face, false);
  bool up = as.IsUPeriodic(), vp = as.IsVPeriodic();
  double uper = up ? as.UPeriod() : 0.0, vper = vp ? as.VPeriod() : 0.0;
  GeomAPI_ProjectPointOnSurf proj(p, s, u0, u1, v0, v1);
  double best_d = std::numeric_limits<double>::infinity();
  double bu = 0, bv = 0;
  gp_Pnt bq;
  for (int i = 1; i <= proj.NbPoints(); ++i) {
    double u, v;
    proj.Parameters(i, u, v);
    double d = proj.Distance(i);
    if (d < best_d && inside_trim(face, u, v, tol)) {
      best_d = d;
      bu = u;
      bv = v;
      bq = proj.Point(i);
    }
  }
  if (!std::isfinite(best_d)) {
    // The foot is outside the trim (or no extremum): the exact distance to the face.
    BRepExtrema_DistShapeShape dss(BRepBuilderAPI_MakeVertex(p).Vertex(), face);
    if (!dss.IsDone() || dss.NbSolution() < 1)
      throw std::runtime_error("projection onto the face failed");
    best_d = dss.Value();
    bq = dss.PointOnShape2(1);
    if (dss.SupportTypeShape2(1) == BRepExtrema_IsInFace) {
      dss.ParOnFaceS2(1, bu, bv);
    } else {
      // On an edge or vertex of the face: parameters by projecting the foot on the surface.
      GeomAPI_ProjectPointOnSurf back(bq, s, u0, u1, v0, v1);
      if (back.NbPoints() > 0) back.LowerDistanceParameters(bu, bv);
    }
  }
  bu = near_branch(bu, up, uper, has_hint, hu);
  bv = near_branch(bv, vp, vper, has_hint, hv);
  return OccProjection{opt(bq), bu, bv, best_d};
}

}  // namespace

std::unique_ptr<OccModel> occ_load(rust::Str path) {
  return guard([&] {
    auto m = std::make_unique<OccModel::Impl>();
    m->shape = read_shape(std::string(path));
    for (int d = 0; d < 4; ++d) TopExp::MapShapes(m->shape, kKinds[d], m->maps[d]);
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
    if (dim == 2) return project_face(TopoDS::Face(s), p, has_hint, hu, hv);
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

rust::Vec<double> occ_curvature(const OccModel& model, int32_t face, double u, double v) {
  return guard([&] {
    const OccModel::Impl& m = model.impl();
    BRepAdaptor_Surface a(TopoDS::Face(m.get(2, face)), false);
    BRepLProp_SLProps p(a, u, v, 2, 1e-9);
    // Where curvature is undefined (a sphere's pole) OCCT raises LProp_NotDefined, which
    // guard() turns into an error for Rust.
    rust::Vec<double> out;
    out.push_back(p.MinCurvature());
    out.push_back(p.MaxCurvature());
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
