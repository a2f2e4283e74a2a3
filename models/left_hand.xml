<!--
  dualgrasp: Shadow Hand E3M5, LEFT hand, without forearm and wrist.
  GENERATED from models/right_hand.xml by dualgrasp::hand::mirror_mjcf; do not edit.

  Written for dualgrasp (see models/README.md). Link offsets, joint axes and joint
  limits are the public kinematic facts of the E3M5 hand; the collision geometry is our
  own set of primitives (capsules, spheres, boxes) sized from the real link dimensions.
  The grasp optimiser (src/hand) reads every number from this file through MuJoCo's
  compiler, so Rust and MuJoCo use exactly the same kinematics and geoms.

  Frames: the root body is the palm, same frame as the Shadow palm link: z from the wrist
  toward the fingers, -y out of the palm (palmar side), thumb on the -x side for this hand.
  The free joint lh_root is the 6-DoF floating wrist.

  Names: every body, joint, geom, site, actuator and default class starts with lh_.
  Mirroring: this file is the right hand mirrored through the palm's x = 0 plane.
  Mirror-sensitive attributes are only pos, quat, axis and fromto (the generator
  rewrites exactly these), so write no euler/xyaxes/zaxis here.
-->
<mujoco model="lh_shadow_hand">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="lh_hand">
      <!--
        Joint dynamics. armature 0.001 kg m^2 stands for the reflected inertia of the
        tendon drive; with it the stiffest actuator below (kp 4 N m/rad) has a natural
        frequency sqrt(kp/armature) of about 63 rad/s, so omega*dt = 0.25 at dt 0.004
        (explicit stiffness is stable well below 2). damping 0.1 N m s/rad gives a
        damping ratio c / (2 sqrt(kp armature)) of about 0.8 (treated implicitly by the
        implicit/implicitfast integrators).
      -->
      <joint type="hinge" damping="0.1" armature="0.001"/>
      <geom contype="1" conaffinity="1" condim="4" friction="1 0.02 0.0001" rgba="0.2 0.2 0.22 1"/>
      <site group="4" size="0.002" rgba="1 0.3 0.1 1"/>
      <!--
        Position actuators, one per finger joint, ctrlrange = joint range (written on each
        actuator). Why these gains: the validator holds a grasp by commanding targets
        beyond the contact configuration (squeeze = 1.1 q, i.e. a joint error of about
        0.1 rad). Holding 1 kg with two hands needs about 9.8 N / (mu 0.6 * 8 contacts),
        i.e. about 2 N normal force per contact; at the 0.05-0.09 m lever of a finger that
        is 0.1-0.2 N m per flexion joint. kp 4 N m/rad gives 0.4 N m at 0.1 rad error
        (2-4x margin), and forcerange +-2 N m caps a fingertip at roughly 20-40 N, in the
        range of the real hand. Abduction and thumb-base joints carry less load: kp 2,
        +-1 N m.
      -->
      <position kp="4" forcerange="-2 2"/>
      <default class="lh_flex">
        <position kp="4" forcerange="-2 2"/>
      </default>
      <default class="lh_side">
        <position kp="2" forcerange="-1 1"/>
      </default>

      <!-- Joint limits of the E3M5 hand (radians). -->
      <default class="lh_knuckle">
        <joint axis="0 1 0" range="-0.349066 0.349066"/>
      </default>
      <default class="lh_proximal">
        <joint axis="1 0 0" range="-0.261799 1.5708"/>
      </default>
      <default class="lh_middle_distal">
        <joint axis="1 0 0" range="0 1.5708"/>
      </default>
      <default class="lh_metacarpal">
        <joint axis="0.573576 0 -0.819152" range="0 0.785398"/>
      </default>
      <default class="lh_thbase">
        <joint axis="0 0 1" range="-1.0472 1.0472"/>
      </default>
      <default class="lh_thproximal">
        <joint axis="1 0 0" range="0 1.22173"/>
      </default>
      <default class="lh_thhub">
        <joint axis="1 0 0" range="-0.20944 0.20944"/>
      </default>
      <default class="lh_thmiddle">
        <joint axis="0 1 0" range="-0.698132 0.698132"/>
      </default>
      <default class="lh_thdistal">
        <joint axis="1 0 0" range="-0.261799 1.5708"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="lh_palm" childclass="lh_hand">
      <freejoint name="lh_root"/>
      <inertial mass="0.3" pos="0 0 0.035" diaginertia="0.00036 0.00053 0.00019"/>
      <!--
        Palm: a back plate over the whole palm, a palmar block under the middle, ring and
        first finger bases, a small block under the first finger knuckle, the thumb-side
        heel and the little-finger-side heel. The region in front of the back plate
        between the heel and the first finger (thenar side) is left open for the thumb.
      -->
      <geom name="lh_palm_back" type="box" size="0.032 0.004 0.048" pos="-0.01 0.008 0.04"/>
      <geom name="lh_palm_core" type="box" size="0.02 0.008 0.048" pos="0.002 -0.004 0.04"/>
      <geom name="lh_palm_ffbase" type="box" size="0.012 0.008 0.007" pos="-0.03 -0.004 0.081"/>
      <geom name="lh_palm_heel" type="box" size="0.011 0.011 0.011" pos="-0.031 -0.007 0.002"/>
      <geom name="lh_palm_lfheel" type="box" size="0.0095 0.011 0.018" pos="0.0315 0 0.01"/>
      <site name="lh_grasp_site" pos="0 -0.035 0.09"/>

      <!-- First finger. -->
      <body name="lh_ffknuckle" pos="-0.033 0 0.095">
        <inertial mass="0.008" pos="0 0 0" diaginertia="2.6e-07 2.6e-07 3.2e-07"/>
        <joint name="lh_FFJ4" class="lh_knuckle"/>
        <geom name="lh_ffknuckle" type="sphere" size="0.009"/>
        <body name="lh_ffproximal">
          <inertial mass="0.03" pos="0 0 0.0225" diaginertia="9.8e-06 1e-05 1.8e-06"/>
          <joint name="lh_FFJ3" class="lh_proximal"/>
          <geom name="lh_ffproximal" type="capsule" size="0.0095" fromto="0 0 0.005 0 0 0.04"/>
          <body name="lh_ffmiddle" pos="0 0 0.045">
            <inertial mass="0.017" pos="0 0 0.0125" diaginertia="2.6e-06 2.7e-06 8.7e-07"/>
            <joint name="lh_FFJ2" class="lh_middle_distal"/>
            <geom name="lh_ffmiddle" type="capsule" size="0.009" fromto="0 0 0.003 0 0 0.022"/>
            <body name="lh_ffdistal" pos="0 0 0.025">
              <inertial mass="0.013" pos="0 0 0.013" diaginertia="1.1e-06 1.3e-06 5.3e-07"/>
              <joint name="lh_FFJ1" class="lh_middle_distal"/>
              <geom name="lh_ffdistal" type="capsule" size="0.008" fromto="0 0 0.006 0 0 0.024"/>
              <site name="lh_fftip" pos="0 -0.004 0.024"/>
            </body>
          </body>
        </body>
      </body>

      <!-- Middle finger. -->
      <body name="lh_mfknuckle" pos="-0.011 0 0.099">
        <inertial mass="0.008" pos="0 0 0" diaginertia="2.6e-07 2.6e-07 3.2e-07"/>
        <joint name="lh_MFJ4" class="lh_knuckle"/>
        <geom name="lh_mfknuckle" type="sphere" size="0.009"/>
        <body name="lh_mfproximal">
          <inertial mass="0.03" pos="0 0 0.0225" diaginertia="9.8e-06 1e-05 1.8e-06"/>
          <joint name="lh_MFJ3" class="lh_proximal"/>
          <geom name="lh_mfproximal" type="capsule" size="0.0095" fromto="0 0 0.005 0 0 0.04"/>
          <body name="lh_mfmiddle" pos="0 0 0.045">
            <inertial mass="0.017" pos="0 0 0.0125" diaginertia="2.6e-06 2.7e-06 8.7e-07"/>
            <joint name="lh_MFJ2" class="lh_middle_distal"/>
            <geom name="lh_mfmiddle" type="capsule" size="0.009" fromto="0 0 0.003 0 0 0.022"/>
            <body name="lh_mfdistal" pos="0 0 0.025">
              <inertial mass="0.013" pos="0 0 0.013" diaginertia="1.1e-06 1.3e-06 5.3e-07"/>
              <joint name="lh_MFJ1" class="lh_middle_distal"/>
              <geom name="lh_mfdistal" type="capsule" size="0.008" fromto="0 0 0.006 0 0 0.024"/>
              <site name="lh_mftip" pos="0 -0.004 0.024"/>
            </body>
          </body>
        </body>
      </body>

      <!-- Ring finger (its abduction axis points the other way than first/middle). -->
      <body name="lh_rfknuckle" pos="0.011 0 0.095">
        <inertial mass="0.008" pos="0 0 0" diaginertia="2.6e-07 2.6e-07 3.2e-07"/>
        <joint name="lh_RFJ4" class="lh_knuckle" axis="0 -1 0"/>
        <geom name="lh_rfknuckle" type="sphere" size="0.009"/>
        <body name="lh_rfproximal">
          <inertial mass="0.03" pos="0 0 0.0225" diaginertia="9.8e-06 1e-05 1.8e-06"/>
          <joint name="lh_RFJ3" class="lh_proximal"/>
          <geom name="lh_rfproximal" type="capsule" size="0.0095" fromto="0 0 0.005 0 0 0.04"/>
          <body name="lh_rfmiddle" pos="0 0 0.045">
            <inertial mass="0.017" pos="0 0 0.0125" diaginertia="2.6e-06 2.7e-06 8.7e-07"/>
            <joint name="lh_RFJ2" class="lh_middle_distal"/>
            <geom name="lh_rfmiddle" type="capsule" size="0.009" fromto="0 0 0.003 0 0 0.022"/>
            <body name="lh_rfdistal" pos="0 0 0.025">
              <inertial mass="0.013" pos="0 0 0.013" diaginertia="1.1e-06 1.3e-06 5.3e-07"/>
              <joint name="lh_RFJ1" class="lh_middle_distal"/>
              <geom name="lh_rfdistal" type="capsule" size="0.008" fromto="0 0 0.006 0 0 0.024"/>
              <site name="lh_rftip" pos="0 -0.004 0.024"/>
            </body>
          </body>
        </body>
      </body>

      <!-- Little finger, on its metacarpal (LFJ5 cups the palm). -->
      <body name="lh_lfmetacarpal" pos="0.033 0 0.02071">
        <inertial mass="0.03" pos="0 0 0.04" diaginertia="1.45e-05 1.64e-05 4.3e-06"/>
        <joint name="lh_LFJ5" class="lh_metacarpal"/>
        <geom name="lh_lfmetacarpal" type="box" size="0.0095 0.011 0.024" pos="-0.0015 0 0.034"/>
        <body name="lh_lfknuckle" pos="0 0 0.06579">
          <inertial mass="0.008" pos="0 0 0" diaginertia="2.6e-07 2.6e-07 3.2e-07"/>
          <joint name="lh_LFJ4" class="lh_knuckle" axis="0 -1 0"/>
          <geom name="lh_lfknuckle" type="sphere" size="0.009"/>
          <body name="lh_lfproximal">
            <inertial mass="0.03" pos="0 0 0.0225" diaginertia="9.8e-06 1e-05 1.8e-06"/>
            <joint name="lh_LFJ3" class="lh_proximal"/>
            <geom name="lh_lfproximal" type="capsule" size="0.0095" fromto="0 0 0.005 0 0 0.04"/>
            <body name="lh_lfmiddle" pos="0 0 0.045">
              <inertial mass="0.017" pos="0 0 0.0125" diaginertia="2.6e-06 2.7e-06 8.7e-07"/>
              <joint name="lh_LFJ2" class="lh_middle_distal"/>
              <geom name="lh_lfmiddle" type="capsule" size="0.009" fromto="0 0 0.003 0 0 0.022"/>
              <body name="lh_lfdistal" pos="0 0 0.025">
                <inertial mass="0.013" pos="0 0 0.013" diaginertia="1.1e-06 1.3e-06 5.3e-07"/>
                <joint name="lh_LFJ1" class="lh_middle_distal"/>
                <geom name="lh_lfdistal" type="capsule" size="0.008" fromto="0 0 0.006 0 0 0.024"/>
                <site name="lh_lftip" pos="0 -0.004 0.024"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Thumb: base tilted 45 degrees about the palm's y axis. -->
      <body name="lh_thbase" pos="-0.034 -0.00858 0.029" quat="0.92388 0 -0.382683 0">
        <inertial mass="0.01" pos="0 0 0" diaginertia="1.6e-07 1.6e-07 1.6e-07"/>
        <joint name="lh_THJ5" class="lh_thbase"/>
        <geom name="lh_thbase" type="sphere" size="0.012"/>
        <body name="lh_thproximal">
          <inertial mass="0.04" pos="0 0 0.019" diaginertia="1.36e-05 1.36e-05 3.1e-06"/>
          <joint name="lh_THJ4" class="lh_thproximal"/>
          <geom name="lh_thproximal" type="capsule" size="0.0115" fromto="0 0 0.008 0 0 0.031"/>
          <body name="lh_thhub" pos="0 0 0.038">
            <inertial mass="0.005" pos="0 0 0" diaginertia="1e-06 1e-06 3e-07"/>
            <joint name="lh_THJ3" class="lh_thhub"/>
            <geom name="lh_thhub" type="sphere" size="0.01"/>
            <body name="lh_thmiddle">
              <inertial mass="0.02" pos="0 0 0.016" diaginertia="5.1e-06 5.1e-06 1.2e-06"/>
              <joint name="lh_THJ2" class="lh_thmiddle"/>
              <geom name="lh_thmiddle" type="capsule" size="0.0105" fromto="0 0 0.004 0 0 0.026"/>
              <body name="lh_thdistal" pos="0 0 0.032" quat="0.707107 0 0 0.707107">
                <inertial mass="0.017" pos="0 0 0.0145" diaginertia="2.3e-06 2.4e-06 1e-06"/>
                <joint name="lh_THJ1" class="lh_thdistal"/>
                <geom name="lh_thdistal" type="capsule" size="0.0095" fromto="0 0 0.0055 0 0 0.0255"/>
                <site name="lh_thtip" pos="0 -0.004 0.026"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!--
    Pairs that overlap by design at the joints (MuJoCo already skips parent-child pairs):
    the proximal phalanges sit in the palm's knuckle row, the thumb's proximal phalanx
    sits on the palm beside its base sphere, the little finger's proximal phalanx folds
    over its metacarpal, and the thumb's proximal and middle phalanges meet around the hub.
    When LFJ5 cups the palm, the little finger's knuckle and proximal phalanx swing into
    the box that stands for the palm's ulnar side (the real palm is shaped to let them
    pass), so those two pairs are excluded as well.
  -->
  <contact>
    <exclude body1="lh_palm" body2="lh_ffproximal"/>
    <exclude body1="lh_palm" body2="lh_mfproximal"/>
    <exclude body1="lh_palm" body2="lh_rfproximal"/>
    <exclude body1="lh_palm" body2="lh_lfknuckle"/>
    <exclude body1="lh_palm" body2="lh_lfproximal"/>
    <exclude body1="lh_palm" body2="lh_thproximal"/>
    <exclude body1="lh_lfmetacarpal" body2="lh_lfproximal"/>
    <exclude body1="lh_thproximal" body2="lh_thmiddle"/>
  </contact>

  <!-- One position actuator per finger joint; ctrlrange = the joint's range. -->
  <actuator>
    <position name="lh_A_FFJ4" joint="lh_FFJ4" class="lh_side" ctrlrange="-0.349066 0.349066"/>
    <position name="lh_A_FFJ3" joint="lh_FFJ3" class="lh_flex" ctrlrange="-0.261799 1.5708"/>
    <position name="lh_A_FFJ2" joint="lh_FFJ2" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_FFJ1" joint="lh_FFJ1" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_MFJ4" joint="lh_MFJ4" class="lh_side" ctrlrange="-0.349066 0.349066"/>
    <position name="lh_A_MFJ3" joint="lh_MFJ3" class="lh_flex" ctrlrange="-0.261799 1.5708"/>
    <position name="lh_A_MFJ2" joint="lh_MFJ2" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_MFJ1" joint="lh_MFJ1" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_RFJ4" joint="lh_RFJ4" class="lh_side" ctrlrange="-0.349066 0.349066"/>
    <position name="lh_A_RFJ3" joint="lh_RFJ3" class="lh_flex" ctrlrange="-0.261799 1.5708"/>
    <position name="lh_A_RFJ2" joint="lh_RFJ2" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_RFJ1" joint="lh_RFJ1" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_LFJ5" joint="lh_LFJ5" class="lh_side" ctrlrange="0 0.785398"/>
    <position name="lh_A_LFJ4" joint="lh_LFJ4" class="lh_side" ctrlrange="-0.349066 0.349066"/>
    <position name="lh_A_LFJ3" joint="lh_LFJ3" class="lh_flex" ctrlrange="-0.261799 1.5708"/>
    <position name="lh_A_LFJ2" joint="lh_LFJ2" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_LFJ1" joint="lh_LFJ1" class="lh_flex" ctrlrange="0 1.5708"/>
    <position name="lh_A_THJ5" joint="lh_THJ5" class="lh_side" ctrlrange="-1.0472 1.0472"/>
    <position name="lh_A_THJ4" joint="lh_THJ4" class="lh_flex" ctrlrange="0 1.22173"/>
    <position name="lh_A_THJ3" joint="lh_THJ3" class="lh_side" ctrlrange="-0.20944 0.20944"/>
    <position name="lh_A_THJ2" joint="lh_THJ2" class="lh_flex" ctrlrange="-0.698132 0.698132"/>
    <position name="lh_A_THJ1" joint="lh_THJ1" class="lh_flex" ctrlrange="-0.261799 1.5708"/>
  </actuator>
</mujoco>
