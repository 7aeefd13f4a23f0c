// Leader paths for the car-following scenarios: a chain of straight lines and circular arcs
// parametrised by arc length (the circle of Fig. 24 and the mixed road of Fig. 25: circles of
// radius 101.6 m and 51.6 m joined by their outer tangents, the bottom straight 300 m long).
// Construction may throw (setup); pose_at() is allocation-free and RT-safe.
#pragma once

#include <vector>

namespace adpilot::follow {

// A point of the path: position, tangent heading (rad, counter-clockwise from +x) and signed
// curvature κ (1/m, > 0 turning left).
struct PathPose {
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;
  double curvature_1pm = 0.0;
};

class Path {
 public:
  // Starts at `start` and appends segments; curvature 0 is a straight line.
  explicit Path(const PathPose& start, bool closed);

  // Appends a segment of constant curvature (throws std::invalid_argument for length <= 0 or
  // non-finite values).
  void append(double length_m, double curvature_1pm);

  // The pose after `s_m` metres; closed paths wrap around, open paths extend their last
  // segment (and a path without segments is a straight line from the start).
  PathPose pose_at(double s_m) const;

  double length_m() const { return length_m_; }
  bool closed() const { return closed_; }

 private:
  struct Segment {
    PathPose start;
    double s0_m = 0.0;
    double length_m = 0.0;
  };
  static PathPose advance(const PathPose& from, double ds_m);

  PathPose start_;
  bool closed_;
  double length_m_ = 0.0;
  std::vector<Segment> segments_;
};

// A counter-clockwise circle of radius r about (cx, cy), starting at its lowest point heading +x.
Path circle_path(double centre_x_m, double centre_y_m, double radius_m);

// Fig. 25: bottom straight of `straight_m` from (0, 0) heading +x, the small circle (radius
// `small_radius_m`) on the right, the upper tangent, the large circle (`large_radius_m`) on the
// left, closed and driven anticlockwise. The tangents are the circles' outer common tangents, so
// both have length `straight_m` and the wrap angles are π ∓ 2ψ with tan ψ = (R − r)/straight.
Path mixed_road_path(double large_radius_m = 101.6, double small_radius_m = 51.6,
                     double straight_m = 300.0);

}  // namespace adpilot::follow
