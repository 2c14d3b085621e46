# The flat-output map the geoflat node serves, latched on ~/flat_output_map (reliable,
# transient_local, depth 1). A robot without a geometric flat output is published too, with
# verdict "none" and the reason; the services then refuse with that reason.
# Conventions: planar robots in the world x-z plane, angles about +y, gravity -z; spatial robots
# (SE(3), R3) in the whole world frame, z up. The flat output is y = g * phi(s)^-1 * h (see the
# geoflat README).

std_msgs/Header header      # stamp: when the map was solved; frame_id: the world frame
string robot                # robot name from the URDF
uint32 generation           # 1 for the first map, +1 for every new one; service answers carry it
string verdict              # "flat", "flat_except" (regular away from a singular set), "approximate" or "none"
string reason               # why (for "approximate" and "none")
float64 constraint_residual # C / integral of sqrt(G) over S (0 for an exact flat output)
float64 cost                # J, the momentum perturbation of the section
float64 min_regularity      # smallest regularity of the lift over S
# The singular set of a "flat_except" map (where the lift is singular); fraction 0, no points and
# NaN regularities when there is none.
float64 singular_fraction   # its estimated fraction of S
float64[] singular_points   # its sampled points, flattened: shape_dimension values each, in shape_joints order
float64 singular_min_regularity_elsewhere     # smallest regularity on the rest of S
float64 singular_median_regularity_elsewhere  # median regularity on the rest of S
float64 error_estimate_position # estimated error of the flat output's position (m); NaN: none
float64 error_estimate_angle    # estimated error of its orientation (rad); NaN: none
string group                # symmetry group: "R1", "R2", "SE2", "R3" or "SE3"
uint32 shape_dimension      # d = dim S, the number of shape coordinates
string[] shape_joints       # the shape coordinates (joint names), d of them
string[] coordinates        # all generalized coordinates in model order (free-flyer: free_flyer_x/z/pitch; spatial: free_flyer_x/y/z/qx/qy/qz/qw)
string reference_link       # link whose group component trivializes the bundle
int32[] winding_turns       # winding of the initial transition map: turns per shape coordinate (0 on intervals)
float64[3] winding_axis     # the unit rotation axis of those turns, in the reference link's frame (+y for planar robots)
uint32 elements             # finite elements over S
float64[] coefficients      # spline coefficients of the section (C2 quintic Hermite, dim G per dof)
string map_json             # the whole map as `geoflat solve --out` writes it (for tools)
