<?xml version="1.0"?>
<!-- A named frame at the end of the chain (e.g. `tool` of an arm without a gripper module). -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:macro name="tool_frame" params="name parent xyz">
    <xacro:mrr_frame name="${name}" parent="${parent}" xyz="${xyz}"/>
  </xacro:macro>
</robot>
