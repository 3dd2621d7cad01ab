<!-- The AUV in open water: lights and a visual seabed that nothing touches (contype = conaffinity = 0). -->
<mujoco model="auv scene">
  <include file="auv.xml"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-20"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.5 0.72 0.85" rgb2="0.1 0.28 0.42" width="512" height="3072"/>
    <texture type="2d" name="seabed" builtin="checker" mark="edge" rgb1="0.6 0.55 0.4" rgb2="0.5 0.45 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="seabed" texture="seabed" texuniform="true" texrepeat="5 5" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="seabed" type="plane" pos="0 0 -30" size="0 0 0.05" material="seabed" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
