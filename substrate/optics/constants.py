"""Constants of the optics."""

#: the seed's design view: normal to the plate
NORMAL_VIEW = (0.0, 0.0, 1.0)
#: refractive index of a PET (Mylar) laser transparency, the seed's film
PET_INDEX = 1.65
#: grid nodes on each side of the axis for bracketing where incoming rays cross the ink plane
ROOT_GRID = 4097
#: bisection steps after bracketing a root on that grid (2**-60 of a grid step: exact)
BISECT_STEPS = 60
#: radial samples across the rim for the 1-D (rotationally symmetric) analyses
RADIAL_SAMPLES = 4001
#: a ray this close to grazing the plate (|cos| below this) answers no light from above
GRAZING_COS = 1e-9

