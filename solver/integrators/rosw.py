"""ROSW: a Rosenbrock-W method (ROS34PW2, ROS34PW3 or ROS35PR) in the motor's frame, frozen
co-rotated Jacobian.

Method. ROS34PW2 of Rang & Angermann, "New Rosenbrock W-methods of order 3
for partial differential algebraic equations of index 1", BIT 45 (2005)
761-787: 4 stages, order 3, embedded order 2, stiffly accurate, L-stable,
and a W-method: its order conditions hold for any matrix A in place of the
Jacobian f_y, so a Jacobian that is frozen and turned along with the triads
keeps order 3 without Newton iterations; each stage is one right-hand side
and one solve with a stored LU. time.tableau = "ros34pw3" takes the same
paper's ROS34PW3 instead (``TABLEAUS``): order 4 with the exact Jacobian and
3 as a W-method, gamma = 1.0686, A-stable with R(inf) = -0.630. Its embedded
solution, as published, is of order 2 (the estimate falls like h^3; tests),
so the controller keeps the exponent 1/3 and the order-4 solution lands at
0.05-0.1 of the tolerance. On Table I tilted (10 ms, tip error at t_end) its
error falls like ~h^4 with the frozen Jacobian: rtol 1e-4, 3e-5, 1e-5 gave
1.6e-5, 3.0e-6, 8.0e-7 L in 1086, 1614, 2369 steps (1.3, 1.6, 2.2 s), so
below ~1e-5 L it is the faster of the two (ros34pw2: 4.4e-7 L at rtol 3e-7,
4255 steps, 4.1 s) and above it the slower (its stiff modes decay only by
0.63 per step: rtol 3e-3, 1.6e-3 L in 0.51 s against ros34pw2's 9.1e-4 L in
0.38 s). Neither a fresher Jacobian (rebuilt every 3e-4 s: 2.5x the
Jacobians, 1.3e-6 L in 2.25 s at rtol 1e-5 with the exponent 1/4) nor a
filtered estimate (W^-1 err, Shampine's: 2727 instead of 2790 steps) helped.

time.tableau = "ros35pr" (designed here, solver.integrators.order_conditions): 5 stages,
order 3 also as a W-method, embedded W-order 2, stiffly accurate, L-stable, gamma = 0.33.
Its stability function was chosen from the 5-stage L-stable family for Table I's lightly
damped pair (below): |e^z - R| at h Om ~ 0.46 is 6.1e-5 against ros34pw2's 1.07e-3, while
|R(iy)| damps y = 10-30 as ros34pw2's does (0.29, 0.095). Its other coefficients keep a
Prothero-Robinson error no larger than ros34pw2's (a stiff mode forced by the slow motion,
as the strains are), its stages bounded (|R_i| <= 1.97) and its order-4 residuals small;
its embedded weights give ros34pw2's estimate (the same z^3 term and stiff ratio Q), so at
equal rtol it takes about ros34pw2's steps at 5-50x less error. Each step costs 5 RHS and
5 solves. On Table I tilted (10 ms, one process, 8 first steps 2e-8-8e-8 s): rtol 5e-3
ended within 1e-3 L from all 8 (4.3-7.4e-4 L, ~150 steps), median 0.207 s, against
ros34pw2's rtol 1e-3 (3 of 8 within, 0.91-1.38e-3 L, 283 steps) at 0.238 s and rtol 7e-4
(8 of 8) at ~0.29 s; the worst strain deviation stayed at 0.006-0.010 (ros34pw2 0.013).
Its limit: it wants a young Jacobian. With one Jacobian frozen for 1 ms on fixed steps its
error falls only like h^1.4-1.7 (the drift enters through the stiff stages; ros34pw2's
PDAE conditions keep it out: h^2.8), with one per step like h^3.8 (tests/test_implicit.py);
so at tight tolerances it rebuilds many (rtol 1e-5: 6.2e-7 L in 1.33 s with 67 Jacobians,
against ros34pw3's 5.3e-7 L in 1.41 s with 31; its largest error over the outputs is then
~8x its end error, ros34pw3's 1.3x). Use it at loose tolerances (tip errors of ~1e-5-1e-2
L): the accuracy report has it at rtol 4e-3, 3.8e-4 L in 0.19-0.28 s, 99.1x-125.8x euler
and 2.85x-3.28x rkc2 over three host states, within 1e-3 L from 8 of 8 first steps, and at
rtol 1.5e-5, 8.3e-7 L in 1.12 s, 3.70x rkc2 (8 of 8 within 1e-6 L).

Tried on Table I tilted (10 ms) and not kept: ROS34PRw (Rang, JCAM 286 (2015)
128-144; L-stable of order 3 with ROS34PW2's gamma, so the same stability
function and the same error on the pair) ended at 2.2e-3 L with 7 rejections and
17 Jacobians at rtol 1e-3 (ros34pw2: 9.1e-4 L, 2, 11) and at 4.1e-5 L in 2.05 s
at rtol 1e-5 (1.3e-5 L in 1.27 s); a 2-stage W-method (ROS2, gamma = 1 + 1/sqrt 2)
needs 5.6-8x ros34pw2's cost per simulated time on the pair at h Om = 0.2-0.45
(|e^z - R(z)| / h from the stability functions). RODASP (Steinebach 1995; 6 stages,
L-stable, Rosenbrock order 4 with an order-3 estimate, but W-order 1; run with the kernel
generalised to 6 stages, not kept): rtol 3e-3 ended at 3.5e-4 L in 213 steps and 0.36 s
(14 Jacobians, 17 factorisations), no faster than ros34pw2 at that error, and at tight
tolerances the frozen Jacobian costs it its order (rtol 1e-4 / 3e-5 / 1e-5: 2.8e-5 /
3.7e-6 / 4.6e-6 L in 1994 / 8474 / 19944 steps, against ros34pw3's 5.3e-7 L in 2646).

Cheaper solves. A symmetric solve was
emulated and not built: J = M B + (kernel gradients, 1/2 [w]x, the frame term
F), M the grand mobility over the free points (symmetric positive definite:
eigenvalues 0.9 to 1.9e8 on Table I) and K = -(B + B^T)/2 positive definite
(1.4e-5 to 256). A = -M K + F serves as the W-matrix (rtol 1e-3: 1.05e-3 L in
273 steps; ros34pw3 at rtol 1e-5: 3.7e-7 L in 2412 steps), A = -M K alone does
not (2.75e-3 L; 4369 steps and 1.4e-5 L). I/(gamma h) + M K = S K with
S = K^-1/(gamma h) + M (SPD; Jacobi-scaled, float32 Cholesky: 8.5e-4 L in 293
steps, F by two Neumann terms): its solve, two strsv over a 1.5 MB triangle
that stays in the L2 cache, takes 0.060 ms against sgetrs' 0.12 ms (LAPACK's
spotrs 0.33 ms), but the frame term needs two of them per W solve. With one
(F as (I - gamma h F)^-1 on the left / right) the steps stay (rtol 1e-3: 304 /
272 steps, 1.03e-3 / 1.27e-3 L; ros34pw3 rtol 1e-5: 2447 / 2453 steps, 8.7e-7 /
4.7e-7 L at t_end, peaks 4.8e-6 / 3.1e-6 L): with ~0.07 ms per solve the cost
model (4 RHS + 4 solves a step, plus Jacobians and factorisations) gives ~1.9 s
there, not the 1.38 s of 3x rkc2. Nor is a cheaper W-matrix at hand: with A
the Jacobian's band (+-4, 8 or 16 points) plus a rank-r SVD of the rest, or J
with the mobility's far part (beyond +-b points, whose eigenvalues fall only
to ~0.1 of the largest at r = 200) truncated to rank r <= 150, the spectral
radius of W_A^-1 (J - A) stays >= 12 at h = 2e-5-1e-4 s, but for the +-16
band at h = 2e-5 s (0.46-0.75; >= 3 at 5e-5 s); dropping only the kernel
gradients (A = M B + F) gives 0.08 / 0.37 at 2e-5 / 1e-4 s.
The HODLR W-matrix (time.w_matrix = "hodlr"; "auto", the default, above
HODLR_MIN_ROWS; solver.integrators.hodlr). J's off-diagonal blocks (halves split down
to 108-row leaves) are compressed once per Jacobian to rank ~30-55 at tol =
time.hodlr_tolerance sigma (0.01; sigma = 1/(gamma h)), each block sampling its last
rank + 12 columns, and W_H^-1 is built exactly in that form for each h: a solve is
then a sum of BLAS gemvs over ~1.5 MB of float32 (0.03 ms against sgetrs' 0.12 ms at
n = 864), a compression takes ~3.3 ms and an inverse ~3 ms in a run (LU: 6.5 ms).
Measured on Table I tilted (10 ms, one process, least of 3): rtol 1e-3 283 steps,
9.1e-4 L in 0.25 s against the dense LU's 283 steps, 9.1e-4 L in 0.35 s (setup 0.11
of the 0.25 s: 12 Jacobians 30 ms, 12 compressions 39 ms, 14 inverses 41 ms);
ros34pw3 at rtol 1e-5 2291-2403 steps, 7.7-9.9e-7 L in 1.23-1.29 s against 2369 steps,
8.0e-7 L in 2.18 s; at 1e-6 / 3e-6 1.41e-7 / 3.03e-7 L (largest over the outputs) in
2.85 / 1.97 s against 1.30e-7 / 2.92e-7 L in 4.91 / 3.59 s. The steps see the
compression through the spectral radius of W_H^-1 W - I (~0.05 tol / sigma): at 0.03
sigma (and at 1e-5 of |J|, ~0.035 sigma at h = 2.6e-5 s) rtol 1e-3 took 6-14
rejections and 17-31 Jacobians, the stiff strains jumping past the step's strain test;
at M = 289 a tolerance of 3e-6 |J| took 36 rejections where 0.01 sigma took 1. At
loose tolerances and in the stiff cases (rtol 0.03, 2 ms) 0.01 sigma took 1.3-8x the dense
LU's strain-rejected steps (b3 x 100: 132 / 267 against 60 / 56 with ros34pw2 / 3; ds
halved 32 / 33 against 17 / 2), 1e-3 sigma as many as it: so each strain-rejected step
with the HODLR form tightens its tolerance 3x (hodlr.HodlrW.tighten, down to 1e-3; S_STRAIN
counts them), after which those cases run as the dense LU does, faster. Where the error
estimate does not see a drifting Jacobian (the buckling hook, below) it does not see W_H's
error either: at 9 ds over the first 10 ms a fixed 0.01 sigma ended at 2.288 degree, 3e-3 at
2.325, 1e-3 at 2.338 (6.2, 6.4, 6.8 s) against the dense LU's 2.341 (7.7 s; converged
2.363); tightened by the strain rejections at 2.350 in 5.6 s. Before it was built (emulated
with compressed dense inverses): band plus low rank, and an H-LU whose sequential solve
took 0.079 ms, would not have reached the targets; a randomised compression in NumPy
took 21 ms (12 of it in the blocks' SVDs, replaced here by a pivoted Cholesky of the
samples' Gram matrix). Tried with it and not kept: an rkc2 start (rkc2 until its steps
grow less than 2x over 4-32 of its steps, rosw after): 0.23-0.40 s at 9.4e-4-1.4e-3 L,
2-9 rejections after the handover, erratic in the switch; JAC_REUSE_STEPS 2 / 3:
1.33e-3 L / 7 rejections; leaves of 54 rows (inverse 1 ms cheaper, solve 8 us dearer).

The start-up and the pair. The start-up
transient holds most of the factorisations (rtol 1e-3: 9 of 11 Jacobians and
11 of 13 LUs, 0.09 of 0.11 s, in the first 0.1 ms; ros34pw3 at rtol 1e-5: 14 /
15 of 27 / 29, 0.13 of 0.26 s), but a Jacobian kept through them (a
refactorisation keeping one younger than 10 steps) took 7 rejections and 22
LUs (1.32e-3 L, 0.40 s), a first step of 3e-7-1e-5 s instead of 3e-8 s moved
the end error within 9.4e-4-1.4e-3 L at 0.34-0.42 s, and an rkc2 start
(0.020 s over the first 25 us against rosw's 0.071 s) would save ~0.05 s of
0.36 s: even a free start-up leaves 0.27 s. With time.pair = "exact"
ros34pw3 errs more (rtol 1e-5: 2.3e-6 L in 2.03 s; 3e-5: 8.5e-6 L in
1.49 s). A chart turning with the rod's own fitted angular velocity instead of
the motor's lowers the fourth tau-derivative of the chart trajectory only
3-4x (RMS over points; 7-10x at the tip) over 0.5-10 ms, ~1.3x longer
order-3 steps, and makes the chart rates depend on tau (the motor turns in
it): not built.

In the transformed form of Hairer & Wanner
(Solving ODEs II, IV.7, eq. 7.25), with u_i the stage increments (units of y),

    (I/(gamma h) - A) u_i = f(y_n + sum_{j<i} a_ij u_j) + sum_{j<i} (c_ij / h) u_j,
    y_{n+1} = y_n + sum_i m_i u_i,    err = sum_i (m_i - mhat_i) u_i,

a = alpha Gamma^-1, c = diag(1/gamma) - Gamma^-1, m = b Gamma^-1,
mhat = bhat Gamma^-1 from the method's (alpha_ij, gamma_ij, b, bhat),
gamma = 0.435866521508459 (``TABLEAU``, ``transformed``).

The state (``frame_rhs``). Every step is taken in a chart around the step's
starting state (X_n, D_n) in the frame that turns with the motor: the chart
point y (M, 6) (positions in um, rotation vectors in rad) stands for the state
Rz(Om tau) (X_n + y_X, R(phi) D_n) at tau after t_n (about the motor axis,
Om = 2 pi omega). The rod, the fluid and the motor are symmetric under
rotations about that axis, so the chart rates
    dy_X/dtau = u - Om e_z x (X - c),   dphi/dtau = J_l(phi)^-1 (w - Om e_z)
do not depend on tau: the ODE is autonomous (no stiff forcing through the
motor's time dependence) and a twirling rod is a steady state of it. Triads
stay rotations of orthonormal triads; the step's end is turned by Rz(Om h).
In the lab frame instead (solver.integrators.chart), the same method with the
motor's f_t left out diverges at steps of 1e-5-1e-4 s (Table I): the stage
states combine positions along chords of the 1500 Hz rotation and the stiff
stretch/shear modes see O((Om h)^2) strains.
The tethered point 0 has no degrees of freedom (n = 6 (M - 1)). Passive
markers ride along with A = 0 in their block (explicit stages, also allowed
by the W-method's conditions), outside the error norm.

The matrix. J_r = dF/dy at y = 0 around a base state (X_r, D_r), over the free
degrees of freedom (n x n; solver.jacobian.motor_frame_jacobian, by locality,
O(M^2); forward differences of frame_rhs when that module is missing). A step
from (X_n, D_n) uses

    A = T J_r T^T,  T = blockdiag(Q_k, Q_k),  Q_k = D_n,k^T D_r,k

(Q_k turns point k's base triad into its current one), so that
I/(gamma h) - A = T (I/(gamma h_r) - J_r) T^T: the LU of
W_r = I/(gamma h_r) - J_r (scipy.linalg.lu_factor, LAPACK dgetrf, in place)
serves every step at h = h_r, and a solve is LAPACK dgetrs (sgetrs on float32 factors
with time.lu_precision = "single", the default) called from the Numba kernel
(``lu_solve_inplace``, O(n^2)) plus 2M small rotations; with the HODLR W-matrix
(above; time.w_matrix "auto" above HODLR_MIN_ROWS) W_r^-1 itself in that form serves
instead (``w_solve``'s mode 1, ``_State.factor``). Measured on
the coarse tilted rod (tests/test_implicit.py): with the turning, one
Jacobian serves 1 ms of fixed steps at 2e-5 s with order 3; without it the
stage states leave the strain limits, and the run needs rejections, >= 5x the
Jacobians and is > 10x less accurate.

Step sizes and the LU. Using h != h_r amounts to A = J + (1/(gamma h) -
1/(gamma h_r)) I, harmless for the order but it inflated the error estimate
4x at h = 1.2 h_r; so a step that the controller wants in [0.9 h_r, 1.5 h_r)
is taken at h_r itself, and outside that band the LU is refactored at the new
h (a last step cut to hit t1 within [0.9, 1/0.9] h_r keeps the LU). A refactorisation that
lengthens the steps is taken only where it pays before the run's next hard stop t_s (a motor
switch or t_end): (t_s - t)(1/h_r - 1/h) steps saved against its cost, n / REFAC_DOF_PER_STEP
steps (a Jacobian and an LU ~11 steps at n = 864); else the steps stay at h_r. Measured on
Table I tilted (10 ms): rtol 1e-3 13 -> 11 Jacobians, 15 -> 13 LUs, 274 -> 283 steps, 0.40 ->
0.37 s; with time.pair = "exact" at rtol 3e-3 18 -> 14 Jacobians, 0.49 -> 0.40 s.

Rebuild policy (counted in Stats.jac_builds, lu_factorizations): the
Jacobian is rebuilt (and refactored) at the current state when a step is
rejected and the Jacobian has served at least one accepted step since it
was built (a rejection with a fresh Jacobian only shrinks h), whenever the LU
must be refactored and the Jacobian has served ``JAC_REUSE_STEPS`` steps,
when the hook state changes, on a restart, and after time.jacobian_max_age of
simulated time (default ``JAC_MAX_AGE_S``: never). The error estimate does not
see a Jacobian that drifts: where the relaxed hook buckles (9 ds, first 10 ms)
J changes by ~500 1/s (relative Frobenius norm; Table I ~2.5 1/s); free steps
rebuild it every ~2 steps and converge, but steps forced to dt_max = 2e-6 s
keep one for ~100 steps and end at 2.03 degree against the converged 2.363,
with 10 rejections; ages capped at 2e-5 / 5e-5 / 1e-4 s give 2.3625 / 2.3584 /
2.3239 (Table I's forced steps converge without a cap). A drift test (every 16
steps |J v - A v| / |J v| for a random v, J v by a forward difference, rebuild
above a threshold) was tried and not kept: it does not tell harm from no harm
(the hook at 2-3 % drift ended 0.0065-0.033 degree off, but the coarse tilted
rod of the tests drifts 1.5-3 % within 1 ms at no loss of order, Table I up to
1.4 %). A fresh Jacobian raises the estimate of the same step: from Table I's state at
1.1 ms (rkc2 at rtol 1e-10), one step of 3.2e-5 s estimates 0.685 (rtol 1e-3's weights)
with J built there and 0.488 with J from 1.0 ms, turned along, while its true local
errors in the same norm are 0.315 and 0.279 (2e-5 s: 0.186 / 0.148 against 0.049 /
0.078). The estimate is 2-4x pessimistic (it measures the embedded order-2 solution)
and jumps with the Jacobian: part of the rejections right after a lengthening
refactorisation (which rebuilds J; rtol 7e-4: err 0.14 -> 1.49 at 1.73x the step, 0.21
-> 1.71 at 1.51x) is that jump. Tried on Table I tilted and not kept, each judged by the
median wall time over 8-24 first steps (2e-8-1e-7 s), which drifts by +-7 % between two
passes of the same settings on this host: a refactorisation keeping a Jacobian younger
than its new step, or one that has served < 4, 8 or 16 steps (also on rejections); the
kept band's lower edge at 0.95 or 1.0 (at 0.7 the shifted A diverges); lengthening only
when the last three proposals agree; 10-30x the tolerance over the first 0.05-0.2 ms;
a controller exponent fitted to the last two steps. None moved the median beyond that
drift (rtol 1e-3: 0.23-0.30 s; 7e-4: 0.25-0.35 s), and the rejections (2-6 a run, each
~a Jacobian and two factorisations) stayed.

Error control as rkc2: weights atol + rtol max(|X_n|, |X_{n+1}|) for position
components (um) and atol + rtol for rotation components (rad), RMS over the
free degrees of freedom, accept when <= 1; h_new = h / quot with
quot = clamp(err^(1/3) / 0.9, 1/5, 5) and Gustafsson's predictive
correction (Hairer & Wanner, RODAS), no increase right after a rejection.
A stage or end state beyond limits.strain_bound / bend_bound, or an end state
whose shear/stretch or bend deviation exceeds 4x the start's (and 0.02), is a
rejected step (h / 4): the stiff strains relax within microseconds and may not
jump within a step, whatever the error estimate says (at rtol >= 0.03 the
position tolerance, rtol |X| ~ 0.1 um, exceeds the segment length). The run
is `diverged` only when the steps shrink to nothing. After a rejection at h
the next steps are capped at 0.8 h, the cap growing 1.25x per accepted step.
Switch times and t_end are step boundaries; output times inside a step get
the step's cubic Hermite interpolant in the motor frame of the step's start
(``hermite_out``), turned by the motor's angle. Cost per step: 4 right-hand
sides (the end state's rates are the next step's first stage), 4 solves.

What sets the step count (Table I, tilted, M = 145, measured): after the first
~2 ms the steps grow like the amplitude of one lightly damped pair of the
motor-frame Jacobian, -345 +- 9252i 1/s at the relaxed state (the tilt, nearly
fixed in the lab, turning backwards at about Om in this frame; every other
eigenvalue below 2.5e4 1/s has |Re| >= 1.1 |Im|, against 0.037), so at a
tip error of 1e-3 L the steps resolve ~9e3 rad/s with h Om ~ 0.15-0.5. At
2 ms the rod is the steady state plus that pair (its component has norm 3.229
of 3.233 in the chart); with it removed from the state, fixed steps of
2.5e-4 s over 0.5 ms err by 2.4e-5 L (3.1e-3 L with it): an integrator that
carries the pair exactly could take ~10x longer steps. time.pair = "exact"
(solver.integrators.pair) carries its linear motion exactly (``pair_setup``,
``pair_add`` in the stages, ``pair_dense_coefficient`` in the dense output):
4-6x fewer steps at 10-200x less error where the pair is linear (Table I at
tilt 0.01, untilted); a step carries it only while its tilt is below
PAIR_MAX_TILT (its own nonlinear terms make the error grow at least like the
amplitude squared) and adds the u-system's time term (``_pair_time_derivative``);
at Table I's tilt 0.1 that comes after ~5.5 ms and about pays for the pair's
upkeep, so it is off by default. A
lab-frame chart of edge rotations (exact for the material's spin) did not
lengthen them: 1.3e-4 L against 1.2e-4 L over 0.4 ms at h = 2.5e-5 s, and
diverged at 5e-5 s. At tight tolerances the frozen Jacobian limits the
accuracy of the transient: at rtol 3e-7 the tip error peaks at 2.4e-6 L near
2 ms (4.1e-7 L at 10 ms); a fresh Jacobian at every step gives 5.2e-7 L with
22 % fewer steps but 7x the wall time, and ages of 1e-5-1e-4 s trade the
peak for refactorisations at no gain in wall time.

Scale: J and the LU are two (6(M-1))^2 arrays (float64, the LU float32 by default; with
the HODLR form J is float32 too unless time.pair or a float64 LU reads it, and its buffers
add O(n k log n): 14 MB at n = 864, 38 MB at n = 1728). The integrator
declares ``dense_jacobian``, so solver.reach refuses a scene whose
3 (6M)^2 doubles exceed the memory budget (half the physical memory) when it
is read, with one line naming rod.ds or rod.filament_length (``max_points``:
the largest M allowed here; use rkc2 beyond).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg as sla
from numba import njit

from ..config import Time
from ..rhs import divergence_code, rhs
from ..rotations import relative_quaternion, rodrigues, rotate_triad
from .base import Integrator
from .chart import chart_state, from_base, jinv_apply, marker_rates, to_base
from .hodlr import LEAF as HODLR_LEAF
from .hodlr import HodlrW, cython_function
from .hodlr import apply as hodlr_apply
from .order_conditions import matrices
from .pair import (
    P_DON,
    P_LI,
    P_LR,
    P_ON,
    P_STALE,
    P_TILT,
    PairTracker,
    pair_accepted,
    pair_add,
    pair_dense_coefficient,
    pair_setup,
)

# Rang & Angermann (2005), Table 4.1 style data: gamma_ii = gamma, the strictly lower alpha_ij and
# gamma_ij, the weights b and the embedded bhat; err_order: err ~ h^err_order per step (the
# embedded method's order + 1), which sets the controller's exponent 1 / err_order.
# ros34pw2: order 3 (also as a W-method), embedded order 2, stiffly accurate, L-stable.
# ros34pw3: order 4 with the exact Jacobian and order 3 as a W-method, A-stable with R(inf) =
# -0.630 (not L-stable). Its embedded method, as published (bhat_4 = 0; the same numbers in
# every implementation we found), is of order 2, not 3: the estimate falls like h^3 (tests/
# test_implicit.py), so the controller's exponent is 1/3 as for ros34pw2.
TABLEAUS = dict(
    ros34pw2=dict(
        gamma=0.435866521508459,
        alpha=((0.0, 0.0, 0.0),
               (0.87173304301691801, 0.0, 0.0),
               (0.84457060015369423, -0.11299064236484185, 0.0),
               (0.0, 0.0, 1.0)),
        gamma_ij=((0.0, 0.0, 0.0),
                  (-0.87173304301691801, 0.0, 0.0),
                  (-0.90338057013044082, 0.054180672388095326, 0.0),
                  (0.24212380706095346, -1.2232505839045147, 0.54526025533510214)),
        b=(0.24212380706095346, -1.2232505839045147, 1.5452602553351020, 0.435866521508459),
        bhat=(0.37810903145819369, -0.096042292212423178, 0.5, 0.2179332607542295),
        err_order=3,
    ),
    ros34pw3=dict(
        gamma=1.0685790213016289,
        alpha=((0.0, 0.0, 0.0),
               (2.5155456020628817, 0.0, 0.0),
               (0.50777280103144085, 0.75, 0.0),
               (0.13959081404277204, -0.33111001065419338, 0.82040559712714178)),
        gamma_ij=((0.0, 0.0, 0.0),
                  (-2.5155456020628817, 0.0, 0.0),
                  (-0.87991339217106512, -0.96014187766190695, 0.0),
                  (-0.41731389379448741, 0.41091047035857703, -1.3558873204765276)),
        b=(0.22047681286931747, 0.0027828278331185935, 0.0071844787635140066,
           0.76955588053404989),
        bhat=(0.31300297285209688, -0.28946895245112692, 0.97646597959903003, 0.0),
        err_order=3,
    ),
    # ros35pr: 5 stages, order 3 (also as a W-method), embedded W-order 2, stiffly accurate,
    # L-stable; designed here (solver.integrators.order_conditions, "ros35pr") for Table I's
    # lightly damped pair (|e^z - R| 17x below ros34pw2's at h Om ~ 0.46) with ros34pw2's
    # estimate scale and a Prothero-Robinson error no larger than ros34pw2's.
    ros35pr=dict(
        gamma=0.33,
        alpha=((0.0, 0.0, 0.0, 0.0),
               (0.008873725791733872, 0.0, 0.0, 0.0),
               (0.4629430233242492, 0.26612813737108576, 0.0, 0.0),
               (0.18906809331951113, 0.2036742897113433, 0.06551171923060821, 0.0),
               (1.552670116021145, -1.2896269869163235, 0.05303148268385062,
                0.6839253882113279)),
        gamma_ij=((0.0, 0.0, 0.0, 0.0),
                  (-0.3183448791815546, 0.0, 0.0, 0.0),
                  (-0.6758847772859691, 0.44726978663976746, 0.0, 0.0),
                  (-1.0241192961114085, 0.07447616262261286, -0.13246458381845813, 0.0),
                  (1.22077611446708, -1.4951518013306808, -0.48694830062465394,
                   0.4313239874882541)),
        b=(2.773446230488225, -2.7847787882470043, -0.43391681794080333, 1.115249375699582,
           0.33),
        bhat=(5.728961985004537, -6.162915495333598, -1.2523978516491845, 2.249350091117684,
              0.4370012708605596),
        err_order=3,
    ),
)
TABLEAU = TABLEAUS[Time.tableau]  # the default of time.tableau
H_KEEP_LO, H_REFAC = 0.9, 1.5  # h / h_r kept at h_r in [0.9, 1.5); refactored outside
JAC_MAX_AGE_S = math.inf  # simulated time a Jacobian may serve (inf: only the rejection test)
PAIR_MAX_TILT = 0.05  # rad: the pair's tilt below which rosw carries it (solver.integrators.pair)
PAIR_REFRESH_TILT = 1.5 * PAIR_MAX_TILT  # rad: above it a new Jacobian's pair is only turned
PAIR_MIN_TURN = 0.05  # rad: h Om from which rosw carries the pair (solver.integrators.pair)
# a refactorisation's cost in steps, n / REFAC_DOF_PER_STEP: measured at n = 864 (M = 145) a
# Jacobian (2.6 ms) and an LU (6.5 ms) cost ~11 steps of 0.85 ms; an LU grows like n^3, a step
# like n^2
REFAC_DOF_PER_STEP = 80.0
# time.w_matrix "auto": the HODLR W-matrix above 4 leaves (n = 432, M = 73: the dense LU took
# 0.100 s and HODLR 0.106 s over Table I's first 3 ms at rtol 1e-3; M = 145: 0.23 / 0.17 s)
HODLR_MIN_ROWS = 4 * HODLR_LEAF
_NO_HODLR = HodlrW(2, leaf=2, k=4)  # lin_of's stand-in: the solve tuple's types, no data
JAC_REUSE_STEPS = 1  # a refactorisation rebuilds a Jacobian that has served this many steps
STRAIN_GROWTH, STRAIN_FLOOR = 4.0, 0.02  # a step may not raise the strain deviations beyond
HCAP_FACTOR, HCAP_GROWTH = 0.8, 1.25  # after a rejection at h: steps <= 0.8 h, cap x1.25 per step


def transformed(tab=TABLEAU):
    """(a, c, m, e, alpha_i) of the transformed form; e = m - mhat."""
    Al, G = matrices(tab)
    Gi = np.linalg.inv(G)
    a = np.tril(Al @ Gi, -1)
    c = np.tril(np.diag(1.0 / np.diag(G)) - Gi, -1)
    m = np.asarray(tab["b"]) @ Gi
    mh = np.asarray(tab["bhat"]) @ Gi
    return a, c, m, m - mh, Al.sum(axis=1)


# ctrl (float64 array, persists across advance calls)
(C_H, C_RTOL, C_ATOL, C_HMAX, C_T, C_HAVEF0, C_TP, C_HP, C_HAVEP, C_HR, C_HAVELU, C_JAGE,
 C_ERROLD, C_HOLD, C_NSTEP, C_LASTREJ, C_HWANT, C_COROT, C_JT, C_JMAXAGE, C_JREUSE,
 C_STRAIN, C_BEND, C_HCAP, C_REFAC, C_HORIZON, C_GAMMA, C_EXPO) = range(28)
N_CTRL = 28
# st (float64 array of per-call accounting)
S_STEPS, S_RHS, S_REJ, S_DTMIN, S_DTMAX, S_ERR, S_SOLVES, S_STRAIN = range(8)
NEED_NONE, NEED_LU, NEED_JAC = 0, 1, 2


# LAPACK dgetrs through scipy's Cython table, called from the Numba kernels with the function
# pointer as an argument (so the kernels stay cacheable): dgetrs(trans, n, nrhs, a, lda, ipiv,
# b, ldb, info), every argument a pointer.
DGETRS = cython_function("lapack", "dgetrs", 9)
SGETRS = cython_function("lapack", "sgetrs", 9)


@njit(cache=True)
def lu_solve_inplace(getrs, LU, ipiv1, v, ibuf, cbuf):
    """v <- W^-1 v by LAPACK dgetrs from getrf's factors of W^T (P W^T = L U) in the F-ordered
    LU, ipiv1 the 1-based pivots; ibuf (4 int32) and cbuf (b'T': solve with the transpose)
    are scratch. O(n^2), bound by reading the factors once (0.12 ms at n = 864 in float32 here;
    a Numba substitution along the factors' contiguous rows, fastmath, took 2.2x as long;
    an explicit inverse of W (sgetri) applied by sgemv takes 0.09 ms on one BLAS thread and
    0.036 ms on two, but the inverse costs 17-25 ms against the LU's 6 ms: with two threads,
    Table I tilted over 10 ms took 0.67 s against 0.40 s at rtol 1e-3 and 2.28 s against
    2.25 s with ros34pw3 at rtol 1e-5)."""
    ibuf[0] = LU.shape[0]
    ibuf[1] = 1
    ibuf[2] = LU.shape[0]
    ibuf[3] = 0
    getrs(cbuf.ctypes, ibuf[0:].ctypes, ibuf[1:].ctypes, LU.ctypes, ibuf[2:].ctypes,
          ipiv1.ctypes, v.ctypes, ibuf[2:].ctypes, ibuf[3:].ctypes)
    return ibuf[3]


@njit(cache=True)
def frame_rotations(D, Dr, Q, first, corot):
    """Q_k = D_k^T Dr_k (rows of D are the triad vectors: D_k[i] = Q_k Dr_k[i]); identity
    when corot is off."""
    for k in range(first, D.shape[0]):
        for a in range(3):
            for b in range(3):
                if corot:
                    s = 0.0
                    for i in range(3):
                        s += D[k, i, a] * Dr[k, i, b]
                    Q[k, a, b] = s
                else:
                    Q[k, a, b] = 1.0 if a == b else 0.0


@njit(cache=True)
def w_solve(lin, Q, rhs, out, first):
    """out <- T W_r^-1 T^T rhs over the free points (T = blockdiag(Q_k, Q_k)); point 0 of a
    tethered rod gets 0. With the dense LU (mode 0) T^T rhs goes straight into the solve
    buffer of ``lin`` (``lin_of``), which has the factors' precision; with the HODLR inverse
    (mode 1, time.w_matrix = "hodlr") into its float32 buffer (solver.integrators.hodlr)."""
    mode, getrs, LU, ipiv1, ibuf, cbuf, v, hl = lin
    if mode[0] == 0:
        to_base(Q, rhs, v, first)
        lu_solve_inplace(getrs, LU, ipiv1, v, ibuf, cbuf)
        from_base(Q, v, out, first)
    else:
        gemv, LF, ND, HO, LO, CO, H32, x32, y32, t32, s32, sc = hl
        to_base(Q, rhs, x32, first)
        hodlr_apply(gemv, LF, ND, HO, LO, CO, H32, x32, y32, t32, s32, sc)
        from_base(Q, y32, out, first)


def lin_of(LU, piv, hd=None):
    """The solve tuple of ``w_solve`` for getrf's factors of W^T in the F-ordered LU
    (float32: sgetrs, float64: dgetrs; solved with trans = 'T'); piv the 1-based pivots
    (int32, kept by reference) and scratch of the factors' precision; hd a
    hodlr.HodlrW whose inverse serves instead while the mode (element 0, 1) is set
    (``_State``), or None (a dummy of the same types)."""
    getrs = SGETRS if LU.dtype == np.float32 else DGETRS
    hd = hd if hd is not None else _NO_HODLR
    return (np.zeros(1, dtype=np.int64), getrs, LU, piv, np.zeros(4, dtype=np.int32),
            np.array([ord("T")], dtype=np.uint8), np.zeros(LU.shape[0], dtype=LU.dtype),
            hd.parts())


@njit(cache=True)
def frame_rhs(X0, D0, y, t, motor, mat, ws, Xs, Ds, R, u, w, F):
    """F (M, 6) <- the chart rates in the frame turning with the motor; returns (strain, bend).

    The state of chart point y at tau after t is Rz(Om tau) applied (about the motor
    point c) to (X0 + y_X, R(phi) D0); by the symmetry of the rod, the fluid and the
    motor about the motor axis, its rates do not depend on tau and are taken at t:
      dy_X/dtau = u - Om e_z x (X - c),   dphi/dtau = J_l(phi)^-1 (w - Om e_z),
    (u, w) the flow at (Xs, Ds) = (X0 + y_X, R(phi) D0), Om = 2 pi omega (rad/s; 0 for a
    free rod). u, w hold the lab-frame velocities of (Xs, Ds) afterwards.
    """
    chart_state(X0, D0, y, Xs, Ds, R)
    worst, bend = rhs(Xs, Ds, t, motor, mat, ws, u, w)
    on = motor[0]
    Om = 2.0 * np.pi * motor[3] if on else 0.0
    c0 = X0[0, 0] if on else 0.0
    c1 = X0[0, 1] if on else 0.0
    M = X0.shape[0]
    for k in range(M):
        F[k, 0] = u[k, 0] + Om * (Xs[k, 1] - c1)
        F[k, 1] = u[k, 1] - Om * (Xs[k, 0] - c0)
        F[k, 2] = u[k, 2]
        jinv_apply(y[k, 3], y[k, 4], y[k, 5], w[k, 0], w[k, 1], w[k, 2] - Om, F, k)
    if on:
        for d in range(6):
            F[0, d] = 0.0
    return worst, bend


@njit(cache=True)
def turn_z(c0, c1, ang, X, D, Y):
    """Rotate positions X (about the axis x = c0, y = c1), triad rows D and markers Y by ang
    about +z, in place."""
    ca = np.cos(ang)
    sa = np.sin(ang)
    for k in range(X.shape[0]):
        x = X[k, 0] - c0
        yy = X[k, 1] - c1
        X[k, 0] = c0 + ca * x - sa * yy
        X[k, 1] = c1 + sa * x + ca * yy
        for i in range(3):
            x = D[k, i, 0]
            yy = D[k, i, 1]
            D[k, i, 0] = ca * x - sa * yy
            D[k, i, 1] = sa * x + ca * yy
    for m in range(Y.shape[0]):
        x = Y[m, 0] - c0
        yy = Y[m, 1] - c1
        Y[m, 0] = c0 + ca * x - sa * yy
        Y[m, 1] = c1 + sa * x + ca * yy


@njit(cache=True)
def turn_vectors_z(ang, V, cols):
    """Rotate the 3-vectors V[k, o:o+3] for o in cols by ang about +z, in place."""
    ca = np.cos(ang)
    sa = np.sin(ang)
    for k in range(V.shape[0]):
        for o in cols:
            x = V[k, o]
            yy = V[k, o + 1]
            V[k, o] = ca * x - sa * yy
            V[k, o + 1] = sa * x + ca * yy


@njit(cache=True)
def marker_frame_rates(Ym, Xs, ws, eps, mu, uy, Om, c0, c1):
    """uy <- marker flow (loads of the last rhs call) minus the frame's Om e_z x (Y - c)."""
    if Ym.shape[0] > 0:
        marker_rates(Ym, Xs, ws, eps, mu, uy)
        for m in range(Ym.shape[0]):
            uy[m, 0] += Om * (Ym[m, 1] - c1)
            uy[m, 1] -= Om * (Ym[m, 0] - c0)


@njit(cache=True)
def fd_jacobian_kernel(X, D, t, motor, mat, ws, J, y, Xs, Ds, R, u, w, F0, F):
    """J (n, n) <- forward differences of frame_rhs at y = 0 around (X, D) at t over the free
    degrees of freedom (point-major, 6 per point); n + 1 right-hand sides; returns n + 1."""
    M = X.shape[0]
    first = 1 if motor[0] else 0
    for k in range(M):
        for d in range(6):
            y[k, d] = 0.0
    frame_rhs(X, D, y, t, motor, mat, ws, Xs, Ds, R, u, w, F0)
    n = 6 * (M - first)
    for col in range(n):
        k = first + col // 6
        d = col % 6
        delta = 1e-7 * max(1.0, abs(X[k, d])) if d < 3 else 1e-7
        y[k, d] = delta
        frame_rhs(X, D, y, t, motor, mat, ws, Xs, Ds, R, u, w, F)
        y[k, d] = 0.0
        for kk in range(first, M):
            for dd in range(6):
                J[6 * (kk - first) + dd, col] = (F[kk, dd] - F0[kk, dd]) / delta
    return n + 1


def fd_jacobian(X, D, t, motor, mat, ws, J):
    """Forward-difference Jacobian of frame_rhs (the motor-frame chart rates)."""
    M = X.shape[0]
    return fd_jacobian_kernel(X, D, t, motor, mat, ws, J, np.zeros((M, 6)), np.empty((M, 3)),
                              np.empty((M, 3, 3)), np.empty((3, 3)), np.empty((M, 3)),
                              np.empty((M, 3)), np.empty((M, 6)), np.empty((M, 6)))


def jacobian_builder():
    """(function, name): the Jacobian of frame_rhs at y = 0, J(X, D, t, motor, mat, ws, J).

    solver.jacobian.motor_frame_jacobian (built by locality, O(M^2)) when that module is
    there, else forward differences (n + 1 right-hand sides).
    """
    try:
        from ..jacobian import motor_frame_jacobian  # the shared dense-Jacobian module
    except ImportError:
        return fd_jacobian, "finite differences"

    def jac(X, D, t, motor, mat, ws, J):
        return motor_frame_jacobian(X, D, t, motor, mat, ws, J,
                                    float(motor[3]) if motor[0] else 0.0)

    return jac, "solver.jacobian.motor_frame_jacobian"


@njit(cache=True)
def hermite_out(Xp, Dp, Xp1, Dp1, F0p, F1p, Yp0, Yp1, UYp0, UYp1, tp, hp, t_out, Om, c0, c1,
                X, D, Y, q, R, yi, pf, PAp):
    """X, D, Y <- the state at t_out inside the step [tp, tp + hp] (cubic Hermite, motor frame).

    Interpolation in the frame of the step's start turning with the motor (frame_rhs):
    with theta = (t - tp)/hp and the Hermite basis h00..h11, positions
    Z = h00 X_n + h01 Z_n+1 + hp (h10 F_n + h11 F_n+1) and triads
    exp([psi_k]) D_k(t_n), psi = h01 phi_k + hp (h10 F^phi_n + h11 J_l(phi)^-1 F^w_n+1),
    where Z_n+1, phi_k (the rotation vector of the end triad relative to D_k(t_n)) and the
    end rates F_n+1 are the step's end taken back by Rz(-Om hp); then everything is turned
    by Rz(Om theta hp) about the motor axis. The motor point (rates 0) gets the motor triad.
    A step that carried the pair (solver.integrators.pair) interpolates y - s instead and
    adds s back: 2 Re(a kappa) on both Z and psi (``pair_dense_coefficient``).
    """
    th = (t_out - tp) / hp
    th2 = th * th
    th3 = th2 * th
    h00 = 2.0 * th3 - 3.0 * th2 + 1.0
    h10 = th3 - 2.0 * th2 + th
    h01 = -2.0 * th3 + 3.0 * th2
    h11 = th3 - th2
    kr = ki = 0.0
    if pf[P_DON] > 0.0:
        kr, ki = pair_dense_coefficient(pf, th, hp, h00, h10, h01, h11)
        kr *= 2.0
        ki *= 2.0
    M = X.shape[0]
    for k in range(M):
        for d in range(3):
            X[k, d] = (h00 * Xp[k, d] + h01 * Xp1[k, d]
                       + hp * (h10 * F0p[k, d] + h11 * F1p[k, d])
                       + PAp[0, k, d] * kr - PAp[1, k, d] * ki)
        relative_quaternion(Dp[k], Dp1[k], q)
        vn = np.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        f = 2.0 * np.arctan2(vn, q[0]) / vn if vn > 0.0 else 2.0
        p0, p1, p2 = f * q[1], f * q[2], f * q[3]
        jinv_apply(p0, p1, p2, F1p[k, 3], F1p[k, 4], F1p[k, 5], yi, k)
        r0 = (h01 * p0 + hp * (h10 * F0p[k, 3] + h11 * yi[k, 3])
              + PAp[0, k, 3] * kr - PAp[1, k, 3] * ki)
        r1 = (h01 * p1 + hp * (h10 * F0p[k, 4] + h11 * yi[k, 4])
              + PAp[0, k, 4] * kr - PAp[1, k, 4] * ki)
        r2 = (h01 * p2 + hp * (h10 * F0p[k, 5] + h11 * yi[k, 5])
              + PAp[0, k, 5] * kr - PAp[1, k, 5] * ki)
        rodrigues(r0, r1, r2, R)
        rotate_triad(Dp[k], R, D[k])
    for m in range(Y.shape[0]):
        for d in range(3):
            Y[m, d] = (h00 * Yp0[m, d] + h01 * Yp1[m, d]
                       + hp * (h10 * UYp0[m, d] + h11 * UYp1[m, d]))
    turn_z(c0, c1, Om * th * hp, X, D, Y)


@njit(cache=True)
def _copy_state(X0, D0, Y0, X, D, Y):
    for k in range(X0.shape[0]):
        for d in range(3):
            X[k, d] = X0[k, d]
            for e in range(3):
                D[k, d, e] = D0[k, d, e]
    for m in range(Y0.shape[0]):
        for d in range(3):
            Y[m, d] = Y0[m, d]


@njit(cache=True)
def _wrms_err(E, X0, Xs, rtol, atol, first):
    """RMS of E over the free points in rkc2's weights (position: atol + rtol max|X|)."""
    M = X0.shape[0]
    acc = 0.0
    for k in range(first, M):
        for d in range(3):
            wt = atol + rtol * max(abs(X0[k, d]), abs(Xs[k, d]))
            acc += (E[k, d] / wt) ** 2
        for d in range(3, 6):
            acc += (E[k, d] / (atol + rtol)) ** 2
    return np.sqrt(acc / (6.0 * (M - first)))


@njit(cache=True)
def _combine(U, coef, i, out, M):
    """out <- sum_{j<i} coef[i, j] U[j]  (coef an (s, s) table), or sum_j coef[j] U[j] (i < 0)."""
    for k in range(M):
        for d in range(6):
            s = 0.0
            if i >= 0:
                for j in range(i):
                    s += coef[i, j] * U[j, k, d]
            else:
                for j in range(U.shape[0]):
                    s += coef[0, j] * U[j, k, d]
            out[k, d] = s


@njit(cache=True)
def _propose(h, err, ctrl, rejected):
    """Next step from err ~ h^p (p = 1 / ctrl[C_EXPO], the embedded order + 1: 3 for ros34pw2),
    Gustafsson-predictive."""
    ex = ctrl[C_EXPO]
    quot = min(5.0, max(0.2, err ** ex / 0.9))
    if ctrl[C_NSTEP] > 0.0 and ctrl[C_ERROLD] > 0.0 and not rejected:
        qg = (ctrl[C_HOLD] / h) * (err * err / ctrl[C_ERROLD]) ** ex / 0.9
        qg = min(5.0, max(0.2, qg))
        quot = max(quot, qg)
    if rejected:
        quot = max(quot, 1.0)
    return h / quot


@njit(cache=True)
def _stage_rhs(U, ca, cc, i, h, Fs, rv, M, first):
    """rv <- Fs + sum_{j<i} (c_ij / h) U_j over the points."""
    for k in range(M):
        for d in range(6):
            s = Fs[k, d]
            for j in range(i):
                s += (cc[i, j] / h) * U[j, k, d]
            rv[k, d] = s


@njit(cache=True)
def _marker_stage(Y0, UYst, ca, i, Ys):
    for m in range(Y0.shape[0]):
        for d in range(3):
            s = Y0[m, d]
            for j in range(i):
                s += ca[i, j] * UYst[j, m, d]
            Ys[m, d] = s


@njit(cache=True)
def _marker_increment(UYs, UYst, cc, i, h, gam):
    """Markers (A = 0 in their block): u_i = gamma h (f_i + sum_{j<i} (c_ij / h) u_j)."""
    for m in range(UYs.shape[0]):
        for d in range(3):
            s = UYs[m, d]
            for j in range(i):
                s += (cc[i, j] / h) * UYst[j, m, d]
            UYst[i, m, d] = gam * h * s


@njit(cache=True)
def _fresh_rates(X0, D0, Y0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, F0, UY0, Om, c0, c1):
    """F0, UY0 <- the frame rates at y = 0 (the step's first stage); returns (strain, bend)."""
    for k in range(X0.shape[0]):
        for d in range(6):
            ys[k, d] = 0.0
    worst, bend = frame_rhs(X0, D0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, F0)
    marker_frame_rates(Y0, Xs, ws, mat[1], mat[2], UY0, Om, c0, c1)
    return worst, bend


@njit(cache=True)
def _pair_time_derivative(pf, PA, GT, X0, D0, F0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, Fs):
    """GT <- G_tau(0, 0) of the u-system G(tau, u) = F(u + s(tau)) - s'(tau): F'(0) s'(0) -
    s''(0), F' s' by a forward difference of frame_rhs (one right-hand side, returned)."""
    M = F0.shape[0]
    for k in range(M):
        for d in range(6):
            ys[k, d] = 0.0
    pair_add(pf[P_LR], pf[P_LI], PA, 0.0, ys, 1.0, True)  # s'(0)
    big = 0.0
    for k in range(M):
        for d in range(6):
            big = max(big, abs(ys[k, d]))
    if big == 0.0:
        GT[:, :] = 0.0
        return 0
    eps = 1e-7 / big
    for k in range(M):
        for d in range(6):
            ys[k, d] *= eps
    frame_rhs(X0, D0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, Fs)
    lr = pf[P_LR]
    li = pf[P_LI]
    l2r = lr * lr - li * li
    l2i = 2.0 * lr * li
    for k in range(M):
        for d in range(6):
            # s''(0) = 2 Re(a lam^2)
            GT[k, d] = ((Fs[k, d] - F0[k, d]) / eps
                        - 2.0 * (PA[0, k, d] * l2r - PA[1, k, d] * l2i))
    return 1


@njit(cache=True)
def ros_kernel(X, D, Y, t_out, t1, ctrl, motor, mat, ws, u, w, uy, bounds, wk, lin, coef, st,
               pair):
    """Advance to t_out (steps never pass t1, the last hits it); returns (t, status, need).

    need = NEED_LU / NEED_JAC: the caller factors a new LU at ctrl[C_HWANT] (after a new
    Jacobian at the integrator's state for NEED_JAC) and calls again; the state is then
    unchanged. Otherwise as rkc2's kernel: with status 0, (X, D, Y) hold the state at
    t_out (a copy or the dense output); on a failure, the last accepted state.
    """
    (X0, D0, Xs, Ds, R, F0, Fs, ys, rv, U, Qr, Dr, Y0, Ys, UY0, UYs, UYst,
     Xp, Dp, Xp1, Dp1, F0p, F1p, Yp0, Yp1, UYp0, UYp1, q, yi) = wk
    ca, cc, cm, ce, cal = coef
    pf, PV, PW, PA, PAp, GT, GS = pair
    M = X.shape[0]
    NY = Y.shape[0]
    on = motor[0]
    first = 1 if on else 0
    strain_bound, bend_bound = bounds
    rtol = ctrl[C_RTOL]
    atol = ctrl[C_ATOL]
    hmax = ctrl[C_HMAX]
    gam = ctrl[C_GAMMA]
    Om = 2.0 * np.pi * motor[3] if on else 0.0
    c0 = X0[0, 0] if on else 0.0
    c1 = X0[0, 1] if on else 0.0
    t = ctrl[C_T]
    if t_out < t and ctrl[C_HAVEP] > 0.0 and t_out >= ctrl[C_TP]:
        hermite_out(Xp, Dp, Xp1, Dp1, F0p, F1p, Yp0, Yp1, UYp0, UYp1, ctrl[C_TP], ctrl[C_HP],
                    t_out, Om, c0, c1, X, D, Y, q, R, yi, pf, PAp)
        return t_out, 0, NEED_NONE
    if ctrl[C_HAVEF0] == 0.0:
        worst, bend = _fresh_rates(X0, D0, Y0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, F0, UY0,
                                   Om, c0, c1)
        st[S_RHS] += 1
        ctrl[C_HAVEF0] = 1.0
        ctrl[C_STRAIN] = worst
        ctrl[C_BEND] = bend
        fin = np.isfinite(_wrms_err(F0, X0, X0, 0.0, 1.0, first))
        bad = divergence_code(fin, worst, bend, strain_bound, bend_bound)
        if bad:
            ctrl[C_HAVEF0] = 0.0
            _copy_state(X0, D0, Y0, X, D, Y)
            return t, bad, NEED_NONE
    nrej_row = 0
    while t < t_out:
        h = min(ctrl[C_H], hmax)
        hprop = h
        # a refactorisation that lengthens the steps must save more steps before the run's
        # next hard stop (ctrl[C_HORIZON]) than it costs (ctrl[C_REFAC], in steps); else the
        # steps stay at h_r
        if (ctrl[C_HAVELU] > 0.0 and h >= H_REFAC * ctrl[C_HR]
                and (ctrl[C_HORIZON] - t) * (1.0 / ctrl[C_HR] - 1.0 / h) < ctrl[C_REFAC]):
            h = ctrl[C_HR]
        last = False
        if t + 1.1 * h >= t1:
            h = t1 - t
            last = True
        elif t + 2.0 * h > t1:
            h = 0.5 * (t1 - t)
        if ctrl[C_HAVELU] == 0.0 or t - ctrl[C_JT] > ctrl[C_JMAXAGE]:
            ctrl[C_HWANT] = h
            return t, 0, NEED_JAC
        ratio = h / ctrl[C_HR]
        if H_KEEP_LO <= ratio < H_REFAC and not last:
            h = ctrl[C_HR]  # the factored step itself (no shift)
        elif not (last and H_KEEP_LO <= ratio <= 1.0 / H_KEEP_LO):
            ctrl[C_HWANT] = h
            return t, 0, NEED_JAC if ctrl[C_JAGE] >= ctrl[C_JREUSE] else NEED_LU
        frame_rotations(D0, Dr, Qr, first, ctrl[C_COROT] > 0.0)
        pon = pf[P_ON] > 0.0
        if pon:  # the lightly damped pair's linear motion, carried exactly (solver.integrators.pair)
            pair_setup(pf, PV, PW, PA, Qr, F0, X0, first)
            # a large pair is not linear (its error ~ tilt^2): resolve it with the steps then
            pon = pf[P_TILT] < PAIR_MAX_TILT and pf[P_STALE] == 0.0
            if pon:  # the u-system's time term (solver.integrators.pair)
                st[S_RHS] += _pair_time_derivative(pf, PA, GT, X0, D0, F0, ys, t, motor, mat, ws,
                                                   Xs, Ds, R, u, w, Fs)
        # ---- the four stages (all rates at t: the motor frame makes them autonomous) ----
        sbad = 0
        for i in range(U.shape[0]):
            if i == 0:
                Fs[:, :] = F0
                UYs[:, :] = UY0
                if pon:
                    pair_add(pf[P_LR], pf[P_LI], PA, 0.0, Fs, -1.0, True)
            else:
                _combine(U, ca, i, ys, M)
                if pon:
                    pair_add(pf[P_LR], pf[P_LI], PA, cal[i] * h, ys, 1.0, False)
                sw, sb = frame_rhs(X0, D0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, Fs)
                if pon:
                    pair_add(pf[P_LR], pf[P_LI], PA, cal[i] * h, Fs, -1.0, True)
                st[S_RHS] += 1
                sbad = max(sbad, divergence_code(True, sw, sb, strain_bound, bend_bound))
                if NY > 0:
                    _marker_stage(Y0, UYst, ca, i, Ys)
                    marker_frame_rates(Ys, Xs, ws, mat[1], mat[2], UYs, Om, c0, c1)
            _stage_rhs(U, ca, cc, i, h, Fs, rv, M, first)
            if pon:  # the u-system's explicit time dependence: + gamma_i h G_tau
                for k in range(M):
                    for d in range(6):
                        rv[k, d] += GS[i] * h * GT[k, d]
            w_solve(lin, Qr, rv, U[i], first)
            st[S_SOLVES] += 1
            _marker_increment(UYs, UYst, cc, i, h, gam)
        _combine(U, ce.reshape(1, -1), -1, rv, M)   # error estimate
        _combine(U, cm.reshape(1, -1), -1, ys, M)   # y_{n+1}
        if pon:
            pair_add(pf[P_LR], pf[P_LI], PA, h, ys, 1.0, False)
        err = _wrms_err(rv, X0, X0, rtol, atol, first)  # (weights refined below)
        ebad = 0
        if np.isfinite(err) and err <= 1.0:
            # the end state (in the start's frame) and its rates: a state beyond the limits
            # is a rejected step, not a divergence, unless the steps have shrunk to nothing
            worst, bend = frame_rhs(X0, D0, ys, t, motor, mat, ws, Xs, Ds, R, u, w, F1p)
            st[S_RHS] += 1
            fin = np.isfinite(_wrms_err(F1p, X0, X0, 0.0, 1.0, first))
            ebad = divergence_code(fin, worst, bend, strain_bound, bend_bound)
            # the stiff strains (relaxed within microseconds) may not jump within a step:
            # an end state whose shear/stretch or bend deviation grew past STRAIN_GROWTH
            # times the start's (and past a floor) is an inaccurate step, whatever err says
            if ebad == 0 and (worst > max(STRAIN_GROWTH * ctrl[C_STRAIN], STRAIN_FLOOR)
                              or bend > max(STRAIN_GROWTH * ctrl[C_BEND], STRAIN_FLOOR)):
                ebad = -1
            err = _wrms_err(rv, X0, Xs, rtol, atol, first)
        tn = t1 if last else t + h
        if not np.isfinite(err) or err > 1.0 or sbad or ebad:
            st[S_REJ] += 1
            nrej_row += 1
            ctrl[C_LASTREJ] = 1.0
            ctrl[C_HCAP] = HCAP_FACTOR * h  # what failed bounds the next steps (see below)
            if np.isfinite(err) and err > 1.0 and not (sbad or ebad):
                ctrl[C_H] = _propose(h, err, ctrl, True)
            else:
                ctrl[C_H] = 0.25 * h
                st[S_STRAIN] += 1
            if nrej_row > 30 or ctrl[C_H] < 1e-15 * max(1.0, abs(t)):
                _copy_state(X0, D0, Y0, X, D, Y)
                code = ebad if ebad > 0 else (sbad if sbad else 1)
                return t, code, NEED_NONE
            if ctrl[C_JAGE] >= 1.0:  # a Jacobian that has served a step: rebuild it
                ctrl[C_HWANT] = min(ctrl[C_H], hmax)
                ctrl[C_HAVELU] = 0.0
                return t, 0, NEED_JAC
            continue
        # ---- accept: keep both ends (in the start's frame) for dense output ----
        nrej_row = 0
        ctrl[C_STRAIN] = worst
        ctrl[C_BEND] = bend
        for k in range(M):
            for d in range(3):
                Xp[k, d] = X0[k, d]
                Xp1[k, d] = Xs[k, d]
                for e in range(3):
                    Dp[k, d, e] = D0[k, d, e]
                    Dp1[k, d, e] = Ds[k, d, e]
            for d in range(6):
                F0p[k, d] = F0[k, d]
        for m in range(NY):
            s = 0.0
            for d in range(3):
                s = Y0[m, d]
                for j in range(UYst.shape[0]):
                    s += cm[j] * UYst[j, m, d]
                Yp0[m, d] = Y0[m, d]
                UYp0[m, d] = UY0[m, d]
                Yp1[m, d] = s
        # the end's rates at y = 0 of its own chart, (u - Om e_z x (X - c), w - Om e_z), and
        # its markers' rates, in the start's frame (the Hermite end data) ...
        for k in range(M):
            F1p[k, 0] = u[k, 0] + Om * (Xs[k, 1] - c1)
            F1p[k, 1] = u[k, 1] - Om * (Xs[k, 0] - c0)
            F1p[k, 2] = u[k, 2]
            F1p[k, 3] = w[k, 0]
            F1p[k, 4] = w[k, 1]
            F1p[k, 5] = w[k, 2] - Om
        for k in range(first):
            for d in range(6):
                F1p[k, d] = 0.0
        marker_frame_rates(Yp1, Xs, ws, mat[1], mat[2], UYp1, Om, c0, c1)
        # ... then the new base state: the end turned by the motor's angle over the step
        _copy_state(Xs, Ds, Yp1, X0, D0, Y0)
        turn_z(c0, c1, Om * (tn - t), X0, D0, Y0)
        F0[:, :] = F1p
        turn_vectors_z(Om * (tn - t), F0, (0, 3))
        UY0[:, :] = UYp1
        turn_vectors_z(Om * (tn - t), UY0, (0,))
        pair_accepted(pf, PA, PAp, tn - t, pon)
        ctrl[C_TP] = t
        ctrl[C_HP] = tn - t
        ctrl[C_HAVEP] = 1.0
        st[S_STEPS] += 1
        st[S_DTMIN] = min(st[S_DTMIN], h)
        st[S_DTMAX] = max(st[S_DTMAX], h)
        st[S_ERR] = err
        t = tn
        ctrl[C_T] = t
        hnew = _propose(h, err, ctrl, ctrl[C_LASTREJ] > 0.0)
        # after a rejection the steps grow back towards the failed size by HCAP_GROWTH per
        # accepted step instead of jumping to it (a 5x jump into the same failure costs a
        # Jacobian and two LUs)
        if ctrl[C_HCAP] > 0.0:
            hnew = min(hnew, ctrl[C_HCAP])
            ctrl[C_HCAP] *= HCAP_GROWTH
        ctrl[C_ERROLD] = max(err, 1e-4)
        ctrl[C_HOLD] = h
        ctrl[C_NSTEP] += 1.0
        ctrl[C_LASTREJ] = 0.0
        ctrl[C_JAGE] += 1.0
        # a step cut to hit t1 keeps the proposal it was cut from unless it asks for less
        ctrl[C_H] = hnew if not last else min(hnew, max(hprop, h))
    if t == t_out or ctrl[C_HAVEP] == 0.0:
        _copy_state(X0, D0, Y0, X, D, Y)
    else:
        hermite_out(Xp, Dp, Xp1, Dp1, F0p, F1p, Yp0, Yp1, UYp0, UYp1, ctrl[C_TP], ctrl[C_HP],
                    t_out, Om, c0, c1, X, D, Y, q, R, yi, pf, PAp)
    return t_out, 0, NEED_NONE


def max_points() -> int:
    """Largest M that solver.reach lets this integrator run on this machine (its dense
    Jacobian, LU and one copy, 3 (6M)^2 float64, within the memory budget)."""
    from ..reach import dense_jacobian_bytes, memory_budget

    M = int(math.sqrt(memory_budget() / 3.0 / 8.0) / 6.0)
    while M > 1 and dense_jacobian_bytes(M) > memory_budget():
        M -= 1
    return M


def uses_hodlr(w_matrix: str, n: int) -> bool:
    """Whether time.w_matrix (auto, dense or hodlr) takes the HODLR W-matrix for n free
    rows: auto above HODLR_MIN_ROWS."""
    return w_matrix == "hodlr" or (w_matrix == "auto" and n > HODLR_MIN_ROWS)


class _State:
    """Arrays and controller memory of one run (kept on the Problem between advance calls)."""

    def __init__(self, prob, tm):
        M = prob.X.shape[0]
        NY = prob.Y.shape[0]
        first = 1 if prob.schedule.enabled else 0
        n = 6 * (M - first)
        ns = len(TABLEAUS[tm.tableau]["b"])
        z6 = lambda: np.zeros((M, 6))  # noqa: E731
        z3 = lambda: np.zeros((NY, 3))  # noqa: E731
        self.wk = (
            np.zeros((M, 3)), np.zeros((M, 3, 3)), np.zeros((M, 3)), np.zeros((M, 3, 3)),
            np.zeros((3, 3)), z6(), z6(), z6(), z6(), np.zeros((ns, M, 6)),
            np.zeros((M, 3, 3)), np.zeros((M, 3, 3)),
            z3(), z3(), z3(), z3(), np.zeros((ns, NY, 3)),
            # dense output: both ends of the last accepted step, their rates, markers
            np.zeros((M, 3)), np.zeros((M, 3, 3)), np.zeros((M, 3)), np.zeros((M, 3, 3)),
            z6(), z6(), z3(), z3(), z3(), z3(), np.zeros(4), z6(),
        )
        # time.lu_precision "single": float32 factors (sgetrf/sgetrs), half the memory that
        # a solve reads (the solve is bound by reading them): measured on Table I tilted,
        # 10 ms, M = 145: 0.84 -> 0.54 s at rtol 3e-4 (tip error 4.15e-4 L both) and
        # 8.88 -> 5.96 s at rtol 1e-7 (1.63e-7 -> 1.70e-7 L)
        dt_lu = np.float32 if tm.lu_precision == "single" else np.float64
        self.LU = np.zeros((n, n), order="F", dtype=dt_lu)
        self.piv = np.zeros(n, dtype=np.int32)  # 1-based (LAPACK)
        # time.w_matrix "hodlr": J compressed per Jacobian, W_H^-1 per h (solver.integrators.
        # hodlr); the dense LU stays as the fallback for a Jacobian whose blocks do not compress
        self.hd = (HodlrW(n, sigma_tol=tm.hodlr_tolerance) if uses_hodlr(tm.w_matrix, n)
                   else None)
        # J itself in float32 where nothing reads it in float64 (the HODLR compression and
        # the float32 LU do not; the carried pair's eigen-solves do): the builder writes it
        # once (its sums are float64), 3 MB instead of 6 and no copy (~0.5 ms a Jacobian)
        j32 = self.hd is not None and tm.pair == "off" and tm.lu_precision == "single"
        self.J = np.zeros((n, n), dtype=np.float32 if j32 else np.float64)
        self.lin = lin_of(self.LU, self.piv, self.hd)
        self.tableau = TABLEAUS[tm.tableau]
        a, c, m, e, al = transformed(self.tableau)
        self.coef = (a, c, m, e, al)
        self.ctrl = np.zeros(N_CTRL)
        self.ctrl[C_H] = tm.dt
        self.ctrl[C_RTOL] = tm.rtol
        self.ctrl[C_ATOL] = tm.atol
        self.ctrl[C_HMAX] = tm.dt_max if tm.dt_max is not None else math.inf
        self.ctrl[C_COROT] = 1.0
        self.ctrl[C_JMAXAGE] = (JAC_MAX_AGE_S if tm.jacobian_max_age is None
                                else float(tm.jacobian_max_age))
        self.ctrl[C_JREUSE] = JAC_REUSE_STEPS
        self.ctrl[C_REFAC] = n / REFAC_DOF_PER_STEP
        self.ctrl[C_GAMMA] = self.tableau["gamma"]
        self.ctrl[C_EXPO] = 1.0 / self.tableau["err_order"]
        self.st = np.zeros(8)
        self.hook_state = prob.hook_state
        self.jac, self.jac_name = jacobian_builder()
        self.started = False
        self.t_last = math.nan
        self.X_out = np.zeros((M, 3))
        self.D_out = np.zeros((M, 3, 3))
        # the carried pair's arrays; gamma_i (rows of Gamma summed) for its time term
        tab = self.tableau
        gsum = [sum(tab["gamma_ij"][i][:i]) + tab["gamma"] for i in range(len(tab["b"]))]
        self.pair = PairTracker(M, first, gsum)
        self.pair_mode = tm.pair

    def restart(self, prob, t0):
        """Take prob's state at t0 as the integrator's state (new F_n, Jacobian, no step)."""
        self.wk[0][:] = prob.X
        self.wk[1][:] = prob.D
        self.wk[12][:] = prob.Y
        self.ctrl[C_T] = t0
        self.ctrl[C_HAVEF0] = 0.0
        self.ctrl[C_HAVEP] = 0.0
        self.ctrl[C_HAVELU] = 0.0
        self.started = True

    @property
    def t(self) -> float:
        return float(self.ctrl[C_T])

    def factor(self, h):
        """W_r = I/(gamma h) - J for the solves: W_H^-1 in HODLR form (time.w_matrix "hodlr"
        and J compressed), else the LU of W_r^T (LAPACK getrf, in place in the F-ordered
        buffer, which holds J^T as a contiguous copy of the C-ordered J; the solves use
        trans = 'T')."""
        self.ctrl[C_HR] = h
        self.ctrl[C_HAVELU] = 1.0
        sigma = 1.0 / (self.tableau["gamma"] * h)
        if self.hd is not None and self.hd.factor(self.J, sigma):
            self.lin[0][0] = 1
            return
        self.lin[0][0] = 0
        n = self.J.shape[0]
        np.negative(self.J, out=self.LU.T)
        # gamma and h are Python floats (NumPy's weak scalars): the shift is added in the
        # factors' precision
        self.LU.flat[:: n + 1] += sigma
        # BLAS threads: solver/__init__.py sets one for the whole package (13 ms
        # single-threaded against 35-200 ms threaded at n = 864 on this 2-core machine)
        lu, piv = sla.lu_factor(self.LU, overwrite_a=True, check_finite=False)
        if lu is not self.LU:  # not expected for an F-ordered float64 buffer
            self.LU[:] = lu
        self.piv[:] = piv + 1

    def update_pair(self, motor):
        """After a new Jacobian and its LU: the pair (solver.integrators.pair) that the steps
        carry, when time.pair is "exact" and the steps turn it by a noticeable angle
        (h Om >= PAIR_MIN_TURN: not in the start-up transient's microsecond steps)."""
        Om = 2.0 * math.pi * float(motor[3]) if motor[0] else 0.0
        if self.pair_mode != "exact" or abs(Om) * float(self.ctrl[C_HR]) < PAIR_MIN_TURN:
            self.pair.off()
        elif not (self.pair.tilt > PAIR_REFRESH_TILT and self.pair.omega == float(motor[3])
                  and self.pair.carry(self.wk[1], frame_rotations)):
            # refined only where the steps may carry it: a pair too large to carry is turned
            # along (carry) so that the steps keep measuring its amplitude
            self.pair.update(self.J, self.wk[1], float(motor[3]), frame_rotations, self.w_solve,
                             float(self.ctrl[C_JT]))

    def w_solve(self, x, trans=False):
        """W^-1 x (W^-T x when trans) with the stored factors of W^T, in float64."""
        if self.lin[0][0] == 1:
            return self.hd.solve(x, trans)
        y = sla.lu_solve((self.LU, self.piv - 1), x.astype(self.LU.dtype), trans=0 if trans else 1,
                         check_finite=False)
        return y.astype(np.float64)

    def rebuild(self, prob, motor):
        """J at the integrator's state and time (the frame base D_r = its triads)."""
        X0, D0 = self.wk[0], self.wk[1]
        t = float(self.ctrl[C_T])
        evals = self.jac(X0, D0, t, motor, prob.mat, prob.ws, self.J)
        if self.hd is not None:
            self.hd.invalidate()
        self.wk[11][:] = D0
        self.ctrl[C_JAGE] = 0.0
        self.ctrl[C_JT] = t
        # finite differences return their RHS count; chart_jacobian calls rhs once
        return int(evals) if isinstance(evals, int) else 1


class ROSW(Integrator):
    name = "rosw"
    order = 3
    explicit = False
    adaptive = True
    dense = True
    dense_jacobian = True  # solver.reach refuses scenes whose (6M)^2 arrays do not fit
    summary = ("Rosenbrock-W ROS34PW2 (L-stable; time.tableau = ros35pr for loose, ros34pw3 "
               "for tight tolerances) in the motor's frame, frozen co-rotated dense Jacobian, W "
               "solved by its LU or its HODLR inverse (time.w_matrix), time.rtol/atol, dense "
               "output")

    def state(self, prob) -> _State:
        stt = prob.integrator_state
        if not isinstance(stt, _State):
            stt = _State(prob, prob.scene.time)
            prob.integrator_state = stt
        return stt

    def advance(self, prob, t0, t1, stats, t_hard=None):
        stt = self.state(prob)
        t0, t1 = float(t0), float(t1)
        hard = t1 if t_hard is None else max(t1, float(t_hard))
        if (not stt.started or t0 != stt.t_last
                or not np.array_equal(stt.X_out[1:], prob.X[1:])
                or not np.array_equal(stt.D_out[1:], prob.D[1:])):
            stt.restart(prob, t0)
        if prob.hook_state != stt.hook_state:  # new material: new F_n and Jacobian
            stt.hook_state = prob.hook_state
            stt.ctrl[C_HAVEF0] = 0.0
            stt.ctrl[C_HAVELU] = 0.0
        st = stt.st
        st[:] = 0.0
        st[S_DTMIN] = np.inf
        motor = prob.motor_args(t0)
        # the horizon over which a refactorisation must pay (ros_kernel)
        stt.ctrl[C_HORIZON] = max(hard, prob.next_hard_stop(t1))
        jac_rhs = n_jac = n_lu = 0
        setup_s = 0.0
        pair_lu0, pair_solves0 = stt.pair.factorizations, stt.pair.solves
        strain_seen = 0.0
        while True:
            t, status, need = ros_kernel(
                prob.X, prob.D, prob.Y, t1, hard, stt.ctrl, motor, prob.mat, prob.ws, prob.u,
                prob.w, prob.uy, prob.bounds, stt.wk, stt.lin, stt.coef, st, stt.pair.arrays,
            )
            if st[S_STRAIN] > strain_seen:
                # a step rejected for its strains (or a non-finite state) while the HODLR
                # W-matrix served: the compression's error shows there first (hodlr.tighten)
                strain_seen = st[S_STRAIN]
                if stt.hd is not None and stt.lin[0][0] == 1:
                    stt.hd.tighten()
            if need == NEED_NONE:
                break
            t_setup = time.perf_counter()
            if need == NEED_JAC:
                jac_rhs += stt.rebuild(prob, motor)
                n_jac += 1
            stt.factor(float(stt.ctrl[C_HWANT]))
            n_lu += 1
            if need == NEED_JAC:
                stt.update_pair(motor)
            setup_s += time.perf_counter() - t_setup
        stats.add(st[S_STEPS], st[S_RHS] + jac_rhs, st[S_REJ], st[S_DTMIN], st[S_DTMAX],
                  st[S_ERR] if st[S_STEPS] else math.nan)
        # the pair's complex LUs and solves (solver.integrators.pair) count with rosw's own
        n_lu += stt.pair.factorizations - pair_lu0
        solves = int(st[S_SOLVES]) + stt.pair.solves - pair_solves0
        stats.add_linear(jac_builds=n_jac, lu_factorizations=n_lu, linear_solves=solves,
                         setup_s=setup_s)
        stt.t_last = t1 if status == 0 else math.nan
        stt.X_out[:] = prob.X
        stt.D_out[:] = prob.D
        return (t1 if status == 0 else t), int(status)
