# The flat-output map the geoflat node serves, latched on ~/flat_output_map (reliable,
# transient_local, depth 1). A robot without a geometric flat output is published too, with
# verdict "none" and the reason; the services then refuse with that reason.
# Conventions: planar robots in the world x-z plane, angles about +y, gravity -z; the flat output is
# y = g * phi(s)^-1 * h (see the geoflat README).

std_msgs/Header header      # stamp: when the map was solved; frame_id: the world frame
string robot                # robot name from the URDF
uint32 generation           # 1 for the first map, +1 for every new one; service answers carry it
string verdict              # "flat", "flat_except" (regular away from a singular set), "approximate" or "none"
string reason               # why (for "approximate" and "none")
float64 constraint_residual # C / integral of sqrt(G) over S (0 for an exact flat output)
float64 cost                # J, the momentum perturbation of the section
float64 min_regularity      # smallest regularity of the lift over S
float64 error_estimate_position # estimated error of the flat output's position (m); NaN: none
float64 error_estimate_angle    # estimated error of its orientation (rad); NaN: none
string group                # symmetry group: "R1", "R2" or "SE2"
string[] shape_joints       # the shape coordinates (joint names)
string[] coordinates        # all generalized coordinates in model order (free-flyer: free_flyer_x/z/pitch)
string reference_link       # link whose group component trivializes the bundle
int32 winding               # winding of the initial transition map (SE(2) on S^1)
uint32 elements             # finite elements over S
float64[] coefficients      # spline coefficients of the section (C2 quintic Hermite, dim G per dof)
string map_json             # the whole map as `geoflat solve --out` writes it (for tools)
