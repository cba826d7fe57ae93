$fn = 64;
// a drilled block with every primitive form
difference() {
    intersection() { cube(2, center = true); sphere(d = 2.6); }
    translate([0, 0, -1.5]) cylinder(h = 3, r = 0.5);
    rotate([90, 0, 0]) cylinder(h = 3, r1 = 0.5, r2 = 0.2, center = true);
    #mirror([1, 1, 0]) scale([1, 2, 0.5]) cube([0.2, 0.3, 4], center = true);
    %sphere(5);
    *cube(9);
}
color("red", 0.5) multmatrix([[1, 0, 0, 3], [0, 1, 0, 0], [0, 0, 1, 0]]) sphere(r = 0.25 * 2 + -(1 - 1));
