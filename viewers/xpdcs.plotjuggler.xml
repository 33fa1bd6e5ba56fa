<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler (3.8 or newer) layout for xpdcs run logs of the two-joint GMF A-500 on the
     star: tracking error, torques, the reference and each channel's latency. Per-joint arrays
     are in the log's joint order ([0] the shoulder, [1] the elbow); latency_s is in the order
     of /joint_states' channel metadata latency_channels (the star's state0, state1, torque0,
     torque1 first). Load a log first (File > Load Data), then this layout (File > Load
     Layout). -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab containers="1" tab_name="xpdcs">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.25;0.25;0.25;0.25">
     <DockArea name="tracking error (rad)">
      <plot style="Lines" flip_x="false" flip_y="false" mode="TimeSeries">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/joint_states/error[0]" color="#d62728"/>
       <curve name="/joint_states/error[1]" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="torques (N m)">
      <plot style="Lines" flip_x="false" flip_y="false" mode="TimeSeries">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/joint_states/commanded_torque[0]" color="#d62728"/>
       <curve name="/joint_states/applied_torque[0]" color="#1f77b4"/>
       <curve name="/joint_states/commanded_torque[1]" color="#2ca02c"/>
       <curve name="/joint_states/applied_torque[1]" color="#9467bd"/>
      </plot>
     </DockArea>
     <DockArea name="reference positions (rad)">
      <plot style="Lines" flip_x="false" flip_y="false" mode="TimeSeries">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/joint_states/reference_position[0]" color="#d62728"/>
       <curve name="/joint_states/reference_position[1]" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="emulated latency per channel (s): the star's state0, state1, torque0, torque1">
      <plot style="Lines" flip_x="false" flip_y="false" mode="TimeSeries">
       <range left="0" right="1" top="1" bottom="-1"/>
       <limitY/>
       <curve name="/joint_states/latency_s[0]" color="#d62728"/>
       <curve name="/joint_states/latency_s[1]" color="#1f77b4"/>
       <curve name="/joint_states/latency_s[2]" color="#2ca02c"/>
       <curve name="/joint_states/latency_s[3]" color="#9467bd"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <previouslyLoaded_Datafiles/>
 <customMathEquations/>
 <snippets/>
</root>
