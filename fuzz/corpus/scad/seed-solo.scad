!union() { sphere(1); cube(3); }
rotate(a = 45, v = [0, 0, 1]) cube([1, 2, 3]);
