<?xml version="1.0"?>
<package format="2">
  <name>recovery_drake</name>
  <version>0.1.0</version>
  <description>Models shipped with recovery_drake: the 3-DOF recovery arm.</description>
  <maintainer email="recovery-drake@example.invalid">recovery_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
