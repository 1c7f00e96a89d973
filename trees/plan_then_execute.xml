<?xml version="1.0" encoding="UTF-8"?>
<!--
  Plan once, then execute: the mission tree without its replan guard. A failed push or navigation
  segment, or a world that strays from the plan, fails the mission at once. Reuses the Plan and Execute
  subtrees of mission.xml through <include>.

  Run it: namo-bt run SCENE with this file as the tree option (README, "Your own trees").
-->
<root BTCPP_format="4" main_tree_to_execute="PlanThenExecute">
  <include path="mission.xml"/>

  <BehaviorTree ID="PlanThenExecute">
    <Sequence name="PlanOnceThenExecute">
      <ObserveWorld name="ObserveWorld" world="{world}"
                    error_code="{observe_error_code}" error_msg="{observe_error_msg}"/>
      <SubTree ID="Plan" _autoremap="true"/>
      <SubTree ID="Execute" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
</root>
