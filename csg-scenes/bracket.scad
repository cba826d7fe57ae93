// bracket.scad: an angle bracket with a shaft, in the CSG subset of
// OpenSCAD (no modules or variables, so repeated parts are written out).
// It shows color() becoming materials, difference/union/intersection,
// rotate, mirror, scale and multmatrix, cylinders given by r, d, r1/r2
// and center, spheres, and $fn, which is read and ignored: every curve is
// exact. Rendered without a scene, it gets the default camera, light and
// checkered ground. Units are millimetres.
$fn = 48;

color("SteelBlue") difference() {
  union() {
    // The base plate.
    cube([60, 40, 8]);
    // The upright, with a round top: a box and a half cylinder.
    cube([8, 40, 30]);
    translate([0, 20, 30]) rotate([0, 90, 0]) cylinder(r = 20, h = 8);
    // A boss around the bearing bore.
    translate([8, 20, 32]) rotate([0, 90, 0]) cylinder(r = 13, h = 4);
    // Two ribs: a box cut on the diagonal by a box turned 45 degrees;
    // the second is the first mirrored across the bracket's middle.
    translate([0, 4, 0]) difference() {
      cube([40, 6, 40]);
      translate([40, -1, 0]) rotate([0, -45, 0]) cube([80, 8, 80]);
    }
    translate([0, 40, 0]) mirror([0, 1, 0]) translate([0, 4, 0]) difference() {
      cube([40, 6, 40]);
      translate([40, -1, 0]) rotate([0, -45, 0]) cube([80, 8, 80]);
    }
  }
  // The bearing bore through upright and boss, with a chamfer (a frustum).
  translate([0, 20, 32]) rotate([0, 90, 0]) cylinder(r = 8.6, h = 40, center = true);
  translate([10.5, 20, 32]) rotate([0, 90, 0]) cylinder(r1 = 8.6, r2 = 10.6, h = 2, $fn = 96);
  // Four counterbored holes in the base.
  translate([25, 12, 0]) cylinder(d = 6, h = 20, center = true);
  translate([25, 12, 5]) cylinder(d = 11, h = 10);
  translate([50, 12, 0]) cylinder(d = 6, h = 20, center = true);
  translate([50, 12, 5]) cylinder(d = 11, h = 10);
  translate([25, 28, 0]) cylinder(d = 6, h = 20, center = true);
  translate([25, 28, 5]) cylinder(d = 11, h = 10);
  translate([50, 28, 0]) cylinder(d = 6, h = 20, center = true);
  translate([50, 28, 5]) cylinder(d = 11, h = 10);
  // A slot across the far end: a box between two half-round ends.
  translate([54, 14, -1]) cube([3, 12, 10]);
  translate([55.5, 14, -1]) cylinder(d = 3, h = 10);
  translate([55.5, 26, -1]) cylinder(d = 3, h = 10);
}

// Socket-head screws in two of the counterbores: a cylinder minus a
// hexagonal socket (the intersection of three boxes 60 degrees apart).
color("DimGray") {
  translate([25, 12, 5]) difference() {
    cylinder(d = 10, h = 5);
    translate([0, 0, 3]) intersection() {
      cube([5, 10, 6], center = true);
      rotate([0, 0, 60]) cube([5, 10, 6], center = true);
      rotate([0, 0, 120]) cube([5, 10, 6], center = true);
    }
  }
  translate([50, 28, 5]) rotate([0, 0, 20]) difference() {
    cylinder(d = 10, h = 5);
    translate([0, 0, 3]) intersection() {
      cube([5, 10, 6], center = true);
      rotate([0, 0, 60]) cube([5, 10, 6], center = true);
      rotate([0, 0, 120]) cube([5, 10, 6], center = true);
    }
  }
}

// The shaft, placed by a matrix that turns its z axis onto the world's x
// axis: a flange, the shaft, a collar with a cross hole, and a knob (a
// sphere flattened by scale).
color([0.85, 0.85, 0.88]) multmatrix([[0, 0, 1, -10], [0, 1, 0, 20], [-1, 0, 0, 32], [0, 0, 0, 1]]) {
  cylinder(r1 = 11, r2 = 12, h = 3);
  cylinder(r = 8.5, h = 42);
  difference() {
    translate([0, 0, 26]) cylinder(r = 11, h = 6);
    translate([0, 0, 29]) rotate([90, 0, 0]) cylinder(d = 3, h = 30, center = true);
  }
  translate([0, 0, 42]) scale([1, 1, 0.55]) sphere(r = 10);
}
