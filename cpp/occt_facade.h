// The C++ side of cadapt's OCCT bridge: one facade class owning a loaded shape and its
// indexed maps of vertices, edges, faces and solids, and the few free functions Rust calls.
// Every opencascade::handle stays on this side. Tags are TopExp::MapShapes indices (1-based),
// which equal Gmsh's entity tags for an imported STEP or BREP.
//
// Errors: OCCT 7.6's Standard_Failure is not a std::exception, so every function catches it
// (and std::exception) and rethrows std::runtime_error, which cxx turns into a Rust Err.
#pragma once

#include <memory>

#include "rust/cxx.h"

struct OccPoint;
struct OccEval;
struct OccProjection;

// The loaded model. Its OCCT state lives behind a pointer to an implementation so that OCCT
// headers stay out of the bridge; it is never mutated after occ_load returns.
class OccModel {
 public:
  struct Impl;
  explicit OccModel(std::unique_ptr<Impl> impl);
  ~OccModel();
  const Impl& impl() const { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

std::unique_ptr<OccModel> occ_load(rust::Str path);
int32_t occ_count(const OccModel& m, int32_t dim);
rust::Vec<int32_t> occ_adjacent(const OccModel& m, int32_t dim, int32_t tag, int32_t to_dim);
rust::Vec<double> occ_bbox(const OccModel& m, int32_t dim, int32_t tag);
bool occ_is_degenerate(const OccModel& m, int32_t edge);
rust::Vec<double> occ_range(const OccModel& m, int32_t dim, int32_t tag);
rust::Vec<double> occ_period(const OccModel& m, int32_t dim, int32_t tag);
OccEval occ_eval(const OccModel& m, int32_t dim, int32_t tag, double u, double v);
OccPoint occ_normal(const OccModel& m, int32_t face, double u, double v, int32_t solid);
// The closest point of entity (dim, tag) to x, with its parameters and distance. An edge:
// within its range (Newton from the hint t, else OCCT's extrema; both ends compared). A face:
// on the face as trimmed: Newton on the surface from the hint (u, v), kept if the face
// classifier puts it in the trim; without a hint or when that foot is outside the trim,
// OCCT's extrema of the untrimmed surface in the trim; then the boundary edges (those whose
// box is nearer than the best so far), parameters from the edge's curve on the face. On a
// periodic entity the parameters take the branch nearest the hint.
OccProjection occ_project(const OccModel& m, int32_t dim, int32_t tag, OccPoint x,
                          bool has_hint, double hu, double hv);
rust::Vec<double> occ_reparam(const OccModel& m, int32_t edge, double t, int32_t face,
                              bool has_hint, double hu, double hv);
int32_t occ_classify_point(const OccModel& m, int32_t solid, OccPoint x, double tol);
double occ_tolerance(const OccModel& m, int32_t dim, int32_t tag);
// The local foot of x on face's untrimmed surface, by Newton from the hint (or, on an
// elementary surface, from its closed-form foot): [x, y, z, u, v, distance, inside (0/1)],
// empty when there is no start or Newton fails. No global search: cheap.
rust::Vec<double> occ_surface_foot(const OccModel& m, int32_t face, OccPoint x, bool has_hint,
                                   double hu, double hv);
// [k_min, k_max] and, unless the point is umbilic, the unit principal directions of k_min
// then k_max (3 components each), in model coordinates.
rust::Vec<double> occ_curvature_frame(const OccModel& m, int32_t face, double u, double v);
double occ_volume(const OccModel& m, int32_t solid);
rust::Vec<int32_t> occ_internal(const OccModel& m, int32_t dim, int32_t tag);
// Distance of x to entity (dim, tag) by BRepExtrema_DistShapeShape: for tests that check
// occ_project by an independent route.
double occ_reference_distance(const OccModel& m, int32_t dim, int32_t tag, OccPoint x);
// The kind of face's surface: "plane", "cylinder", "cone", "sphere", "torus", "bezier",
// "bspline", "periodic bspline", "revolution", "extrusion", "offset" or "other".
rust::String occ_surface_kind(const OccModel& m, int32_t face);
// A self-check of face's trim grid, for tests: n × n points spread over the face's
// parameter box (jittered lattice, a fixed sequence), each asked twice through the grid (the
// second time most cells know their state) and once of the classifier alone. Returns
// [points, cells known on the second pass, answers that differ from the classifier's, 1 if
// the face has a grid else 0].
rust::Vec<int64_t> occ_trim_grid_check(const OccModel& m, int32_t face, int32_t n);
