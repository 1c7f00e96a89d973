<?xml version="1.0" encoding="UTF-8"?>
<!--
  Two attempts through one user subtree. "Attempt" observes, plans and executes; it is used twice, with
  its deviation_m port remapped to a different literal each time: the first attempt stops as soon as a
  box strays 0.15 m from its plan, the second tolerates 0.30 m. The subtree's model gives the port a
  type and a default. Reuses Plan and Execute from mission.xml.

  Run it: namo-bt run SCENE with this file as the tree option (README, "Your own trees").
-->
<root BTCPP_format="4" main_tree_to_execute="TwoAttempts">
  <include path="mission.xml"/>

  <BehaviorTree ID="TwoAttempts">
    <Fallback name="StrictThenLenient">
      <SubTree ID="Attempt" name="StrictAttempt" deviation_m="0.15" _autoremap="true"/>
      <SubTree ID="Attempt" name="LenientAttempt" deviation_m="0.30" _autoremap="true"/>
    </Fallback>
  </BehaviorTree>

  <BehaviorTree ID="Attempt">
    <Sequence name="Attempt">
      <ObserveWorld name="ObserveWorld" world="{world}"
                    error_code="{observe_error_code}" error_msg="{observe_error_msg}"/>
      <SubTree ID="Plan" _autoremap="true"/>
      <SubTree ID="Execute" deviation_m="{deviation_m}" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="Attempt">
      <input_port name="deviation_m" type="float" default="0.15">how far a box may stray from its plan</input_port>
    </SubTree>
  </TreeNodesModel>
</root>
