<!--
  quad_load.xml: the planar quadruped SLIP pulling a load (../../shared/design/MODEL.md, sections 4-5),
  as a MuJoCo model. Defaults are the Table-I start values; sledmj.engines.mujoco.spec sets every
  parameter from a sledmj Model through MjSpec, so this file is also the single source of the
  model's structure.

  Units: model units throughout (torso mass 1, |gravity| 1, torso length 1, time sqrt(l0/g)).
  The world frame is the slope's frame: x runs along the ground (downhill for theta_s > 0), z is
  normal to it, and the slope enters only through the tilted gravity vector. The model is planar:
  every joint moves in the x-z plane and every hinge turns about -y, so that a positive angle
  raises the front of the torso (pitch) and swings a leg's foot forward (alpha), as in MODEL.md.

  View it with:  python -m mujoco.viewer --mjcf=models/quad_load.xml   (then load keyframe "apex")
  Why each setting is what it is, and the measurements behind them: docs/mujoco-model.md.
-->
<mujoco model="quad_load">
  <compiler angle="radian" autolimits="true"/>

  <!--
    gravity = (sin theta_s, 0, -cos theta_s) with theta_s = 0.1 (Table I).
    timestep 1.6e-3: the engine locates touchdowns, liftoffs and apexes inside a step (a sub-step
    to the instant), so the step is set by the integrator's error and the contacts' softness, not
    by where events fall. Contacts (and the leg stop) have the time constant 2e-3 (1.25 steps; the
    refsafe flag, which would clamp it to 2 steps, is off) with damping ratio 2: the same contact as
    at the earlier default timestep 1e-3 (2 steps), so a foot sinks as deep at its liftoff. Euler:
    nothing is damped except by constraints, so semi-implicit Euler equals implicitfast. Elliptic
    cones with a large impratio make friction nearly rigid (the model's feet do not slip). PGS, 20
    sweeps: friction at the edge of the cone converges (it stops at its tolerance where it has).
    The engine's "fast" preset (MujocoEngine.preset("fast")) runs timestep 2e-3, 2 steps to the
    contact's time constant, 20 sweeps, and arms a stance leg for liftoff only past 1e-3 l of
    compression: faster still, but it misses a pinned two-stride gallop and the authors' Octave
    run. Measurements: docs/mujoco-model.md, sections 3-4.
  -->
  <option timestep="1.6e-3" integrator="Euler" gravity="0.0998334 0 -0.9950042"
          cone="elliptic" impratio="100" solver="PGS" iterations="20" ls_iterations="50"
          tolerance="1e-8">
    <flag refsafe="disable"/>
  </option>

  <visual>
    <global offwidth="1920" offheight="1080"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.86 0.88 0.90" rgb2="0.74 0.77 0.80"/>
    <material name="ground" texture="grid" texrepeat="2 2" texuniform="true"/>
    <texture name="sky" type="skybox" builtin="gradient" width="64" height="64"
             rgb1="0.97 0.98 1.0" rgb2="0.85 0.89 0.95"/>
  </asset>

  <default>
    <!-- Visual geoms never collide and carry no mass: dynamics come from explicit inertials. The
         engine compiles the model without them (the same dynamics, fewer geoms to collide); the
         viewer and the renderer keep them. -->
    <geom contype="0" conaffinity="0" mass="0" group="1"/>
    <default class="swing">
      <!-- The leg's hinge at hip/shoulder. Its torsional spring is the swing spring: a foot of
           mass m_f at distance l swings with omega^2 = K / (m_f l^2), so K = k_swing * m_f gives
           the model's omega^2 = k_swing / l^2 (default 20 * 1e-4). springref 0: rest at alpha = 0
           (leg along the torso's normal). The engine sets K per swing phase and to 0 in stance. -->
      <joint type="hinge" axis="0 -1 0" stiffness="0.002" springref="0" damping="0"/>
    </default>
    <default class="spring">
      <!-- The leg spring: a slide along the leg (positive = longer), stiffness k_H or k_F, rest
           at q = 0 (leg length l). range [-0.8 l, 0]: a hard stop at rest length, so a swinging
           leg is held at l (the model's rigid swing leg) and a stance leg lifts off when it is
           back at l. The stop is stiff (time constant 2 steps, damping ratio 2). The engine replaces
           the stop by a stiff, critically damped spring at rest length while the leg swings (its
           leg_stop = "spring" setting: no constraint row) and by the leg spring in stance. -->
      <joint type="slide" axis="0 0 -1" stiffness="10" springref="0" damping="0"
             range="-0.8 0" solreflimit="2e-3 2" solimplimit="0.99 0.999 0.001"/>
    </default>
    <default class="foot">
      <!-- The only colliding geoms (contype 1 against the ground's conaffinity 1; feet never
           collide with each other). Foot mass m_f = 1e-4: the model's massless leg is the limit
           m_f -> 0 (events move about linearly with m_f). Radius r = 2e-3; the ground plane sits
           at z = -r, so the foot's centre, at leg length l from the hip, touches down at z = 0 as
           in the model. friction 2 > tan(psi) of every stance leg: no slip. MuJoCo scales contact
           softness by the effective mass, so a light foot pressed by the leg sinks
           ~ (1 - d) F (ratio tc)^2 / m_f: time constant tc = 2 steps, impedance d = 0.99-0.999,
           damping ratio 2 (the engine stops the foot at its touchdown instant, so it does not bounce). Measurements:
           docs/mujoco-model.md, sections 3-4. -->
      <geom type="sphere" size="0.002" mass="1e-4" contype="1" conaffinity="0" condim="3"
            friction="2 0 0" solref="2e-3 2" solimp="0.99 0.999 0.001" group="2"/>
    </default>
    <default class="limb">
      <geom type="capsule" size="0.022" rgba="0.45 0.45 0.48 1"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 -2 6" dir="0.2 0.6 -1" diffuse="0.5 0.5 0.5"/>
    <!-- Ground at z = -r_foot (see class "foot"). Only contype/conaffinity make it collide.
         MuJoCo averages solref/solimp of the two geoms in contact: same values as the feet. -->
    <geom name="ground" type="plane" size="0 0 0.1" pos="0 0 -0.002" material="ground"
          contype="0" conaffinity="1" condim="3" solref="2e-3 2" solimp="0.99 0.999 0.001" group="0"/>

    <!-- Torso: mass 1 - 4 m_foot (the whole body weighs the model's 1), pitch inertia J = 1.1,
         CoM at the body origin. Slide x, slide z (ref so that qpos z is the CoM height), pitch
         hinge. Hip at -l_b, shoulder at 1 - l_b. -->
    <body name="torso" pos="0 0 0.9">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1" ref="0.9"/>
      <joint name="pitch" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="0.9996" diaginertia="1.1 1.1 1.1"/>
      <geom name="torso" type="capsule" fromto="-0.5 0 0 0.5 0 0" size="0.07" rgba="0.20 0.33 0.55 1"/>
      <geom name="head" type="sphere" pos="0.58 0 0.06" size="0.09" rgba="0.20 0.33 0.55 1"/>
      <site name="com" pos="0 0 0" size="0.025" rgba="1 1 1 1"/>
      <!-- Side-on camera that follows the torso (aimed between torso and load, so that both and
           the tugline are in view), rolled by theta_s so that the true horizontal is level in the
           image and the ground shows its slope (the builder re-rolls it with theta_s). -->
      <camera name="side" mode="track" pos="-0.7 -3.5 -0.35" xyaxes="0.9950042 0 0.0998334 -0.0998334 0 0.9950042" fovy="45"/>

      <!-- Legs, model order BL, FL, BR, FR. Each: hinge body at hip/shoulder (no mass of its own),
           foot body at leg length l on the leg spring slide, foot mass m_foot = 1e-4. MuJoCo
           refuses a massless moving body, so each hinge body holds 1e-9 at the hip (adds 1e-12
           to the swing inertia m_foot l^2 = 1e-4: nothing). -->
      <body name="BL_leg" pos="-0.5 0 0">
        <joint name="BL_swing" class="swing"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
        <geom name="BL_limb" class="limb" fromto="0 0 0 0 0 -1"/>
        <body name="BL_foot" pos="0 0 -1">
          <joint name="BL_spring" class="spring"/>
          <geom name="BL_foot" class="foot"/>
          <geom name="BL_paw" type="sphere" size="0.05" rgba="0.12 0.47 0.71 1"/>
          <site name="BL_foot" size="0.005"/>
        </body>
      </body>
      <body name="FL_leg" pos="0.5 0 0">
        <joint name="FL_swing" class="swing"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
        <geom name="FL_limb" class="limb" fromto="0 0 0 0 0 -1"/>
        <body name="FL_foot" pos="0 0 -1">
          <joint name="FL_spring" class="spring"/>
          <geom name="FL_foot" class="foot"/>
          <geom name="FL_paw" type="sphere" size="0.05" rgba="1.00 0.50 0.05 1"/>
          <site name="FL_foot" size="0.005"/>
        </body>
      </body>
      <body name="BR_leg" pos="-0.5 0 0">
        <joint name="BR_swing" class="swing"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
        <geom name="BR_limb" class="limb" fromto="0 0 0 0 0 -1"/>
        <body name="BR_foot" pos="0 0 -1">
          <joint name="BR_spring" class="spring"/>
          <geom name="BR_foot" class="foot"/>
          <geom name="BR_paw" type="sphere" size="0.05" rgba="0.84 0.15 0.16 1"/>
          <site name="BR_foot" size="0.005"/>
        </body>
      </body>
      <body name="FR_leg" pos="0.5 0 0">
        <joint name="FR_swing" class="swing"/>
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
        <geom name="FR_limb" class="limb" fromto="0 0 0 0 0 -1"/>
        <body name="FR_foot" pos="0 0 -1">
          <joint name="FR_spring" class="spring"/>
          <geom name="FR_foot" class="foot"/>
          <geom name="FR_paw" type="sphere" size="0.05" rgba="0.17 0.63 0.17 1"/>
          <site name="FR_foot" size="0.005"/>
        </body>
      </body>
    </body>

    <!-- Load: mass M_L = 0.1 on a slide-x at height H_L = 0.7 (the tugline's load end).
         gravcomp 1 cancels gravity on it, so the slope does not pull it (the authors' law);
         its friction is the actuator below. ref: qpos is the load's absolute x. -->
    <body name="load" pos="-2.6 0 0.7" gravcomp="1">
      <joint name="x_load" type="slide" axis="1 0 0" ref="-2.6"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="0.01 0.01 0.01"/>
      <geom name="load" type="box" size="0.16 0.12 0.09" rgba="0.55 0.38 0.22 1"/>
      <geom name="load_strut" type="capsule" fromto="0 0 0 0 0 -0.7" size="0.01" rgba="0.4 0.4 0.4 1"/>
      <site name="hitch" pos="0 0 0" size="0.02" rgba="1 1 1 1"/>
    </body>
  </worldbody>

  <tendon>
    <!-- Tugline: tension only. The two-valued springlength "0 l_t" is a dead band: no force while
         the CoM-to-hitch distance d <= l_t = 2, k_t (d - l_t) beyond it (k_t = 10); it never pushes. -->
    <spatial name="tugline" stiffness="10" springlength="0 2" damping="0" width="0.008" rgba="0.1 0.1 0.1 1">
      <site site="com"/>
      <site site="hitch"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- Load friction, the authors' law: a constant force mu cos(theta_s) = 0.0995 that always
         opposes +x (not Coulomb: it acts even on a stopped or reversing load). An affine bias
         with zero gain is a constant force that needs no control input. -->
    <general name="load_friction" joint="x_load" gainprm="0" biastype="affine" biasprm="-0.0995004 0 0"/>
  </actuator>

  <keyframe>
    <!-- A plausible stride-start apex: x z pitch, then hinge and slide of BL FL BR FR, x_load. -->
    <key name="apex"
         qpos="0 0.9 0.07  1.0 0  -0.7 0  0.7 0  -0.3 0  -2.13"
         qvel="4.8 0 0.07  -0.6 0  2.5 0  2.9 0  -0.3 0  5.0"/>
  </keyframe>
</mujoco>
