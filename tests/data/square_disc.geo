// The square [-2, 2]^2 with an inner disc of radius 1 as two surfaces sharing the circle
// (OpenCASCADE BooleanFragments): physical surfaces "matrix" (1) and "inclusion" (2),
// physical curves "sides" (3) and "interface" (4).
SetFactory("OpenCASCADE");
Rectangle(1) = {-2, -2, 0, 4, 4};
Disk(2) = {0, 0, 0, 1};
BooleanFragments{ Surface{1}; Delete; }{ Surface{2}; Delete; }
inner[] = Surface In BoundingBox{-1.1, -1.1, -1, 1.1, 1.1, 1};
outer[] = Surface{:};
outer[] -= inner[];
circle[] = Curve In BoundingBox{-1.1, -1.1, -1, 1.1, 1.1, 1};
sides[] = Curve{:};
sides[] -= circle[];
Physical Surface("matrix", 1) = outer[];
Physical Surface("inclusion", 2) = inner[];
Physical Curve("sides", 3) = sides[];
Physical Curve("interface", 4) = circle[];
