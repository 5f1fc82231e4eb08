// The [-2, 2] x [-1, 1] plate with a circular hole of radius 0.5 at the origin
// (OpenCASCADE): physical curves "outer" (1) and "hole" (2), physical surface "plate" (10).
SetFactory("OpenCASCADE");
Rectangle(1) = {-2, -1, 0, 4, 2};
Disk(2) = {0, 0, 0, 0.5};
BooleanDifference(3) = { Surface{1}; Delete; }{ Surface{2}; Delete; };
hole[] = Curve In BoundingBox{-0.6, -0.6, -1, 0.6, 0.6, 1};
outer[] = Abs(Boundary{ Surface{3}; });
outer[] -= hole[];
Physical Curve("outer", 1) = outer[];
Physical Curve("hole", 2) = hole[];
Physical Surface("plate", 10) = {3};
