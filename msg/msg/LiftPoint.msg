# One point of a lifted trajectory: flags, diagnostics and the feed-forward inputs.
bool ok                     # false: not lifted (bad point), near-singular, or not converged
string message              # why ok is false (empty otherwise)
float64 residual            # |e|, the normalized unactuated residual at the answer
float64 regularity          # |de/ds| (per rad of shape); below 1e-3 counts as near-singular
float64 input_residual      # |F u - tau| / |tau| of the actuated equations
float64[] inputs            # feed-forward inputs in the order of LiftTrajectory's input_names (N, N m)
