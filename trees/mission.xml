<?xml version="1.0" encoding="UTF-8"?>
<!--
  namo-bt mission: decide detour-or-interact, relocate blockers (LLM dependency expansion only when
  direct relocation planning fails), navigate to the goal. A failed push or navigation segment, or a
  world that deviates from the plan, fails PlanAndExecute; ReplanGuard then re-observes the world and
  replans (bounded and rate limited), and finally fails cleanly.
-->
<root BTCPP_format="4" main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <RateLimitedReplan name="ReplanGuard" max_replans="3" min_interval_ms="200" replans="{replans}">
      <Sequence name="PlanAndExecute">
        <ObserveWorld name="ObserveWorld" world="{world}"/>
        <SubTree ID="Plan" _autoremap="true"/>
        <SubTree ID="Execute" _autoremap="true"/>
      </Sequence>
    </RateLimitedReplan>
  </BehaviorTree>

  <BehaviorTree ID="Plan">
    <Sequence name="Plan">
      <DecideDetourOrInteract name="DecideDetourOrInteract" scene="{scene}" world="{world}" plan="{plan}"
                              strategy="{strategy}" hypothesis="{hypothesis}" route="{route}"/>
      <Fallback name="DetourOrRelocate">
        <IsStrategy name="IsNavigationOnly" strategy="{strategy}" expected="navigation-only"/>
        <Sequence name="Interact">
          <InferBlockers name="InferBlockers" scene="{scene}" world="{world}" plan="{plan}" blockers="{blockers}"
                         reference="{reference}"/>
          <Fallback name="RelocationPlanning">
            <PlanRelocation name="PlanRelocation" scene="{scene}" world="{world}" blockers="{blockers}"
                            reference="{reference}" relocations="{relocations}" route="{route}" hypothesis="{hypothesis}"
                            failure="{relocation_failure}"/>
            <ExpandDependenciesLLM name="LLMDependencyExpansion" scene="{scene}" world="{world}"
                                   blockers="{blockers}" failure="{relocation_failure}"
                                   relocations="{relocations}" route="{route}" hypothesis="{hypothesis}"
                                   llm_calls="{llm_calls}"/>
          </Fallback>
        </Sequence>
      </Fallback>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="Execute">
    <ReactiveSequence name="MonitoredExecution">
      <WorldConsistent name="WorldConsistent" relocations="{relocations}" index="{relocation_index}"
                       tolerance_m="{deviation_m}"/>
      <IfThenElse name="DetourOrInteract">
        <IsStrategy name="ExecuteNavigationOnly" strategy="{strategy}" expected="navigation-only"/>
        <Navigate name="NavigateDetour" route="{route}" goal="{goal}"/>
        <Sequence name="RelocateThenNavigate">
          <ForEachRelocation name="ForEachRelocation" relocations="{relocations}" relocation="{relocation}"
                             index="{relocation_index}">
            <SubTree ID="Relocate" _autoremap="true"/>
          </ForEachRelocation>
          <Navigate name="NavigateToGoal" route="{route}" goal="{goal}"/>
        </Sequence>
      </IfThenElse>
    </ReactiveSequence>
  </BehaviorTree>

  <BehaviorTree ID="Relocate">
    <!-- Push face segment by face segment: the planned segments of the relocation (or one online
         segment). Between two segments the pusher is on the wrong face, so IsOnSegmentFace fails and
         SwitchContact moves it to the next segment's planned mode; every switch is a node visit. -->
    <Sequence name="Relocate">
      <Timeout name="ApproachTimeout" msec="120000">
        <Approach name="Approach" relocation="{relocation}" position_tolerance_m="0.05"/>
      </Timeout>
      <RetryUntilSuccessful name="ContactRetry" num_attempts="2">
        <MakeContact name="MakeContact" relocation="{relocation}" contact_mode="{contact_mode}"/>
      </RetryUntilSuccessful>
      <ForEachSegment name="ForEachSegment" relocation="{relocation}" segment="{segment}" index="{segment_index}">
        <Sequence name="PushSegment">
          <Fallback name="ContactOnSegmentFace">
            <IsOnSegmentFace name="OnSegmentFace" segment="{segment}" contact_mode="{contact_mode}"/>
            <Timeout name="SwitchTimeout" msec="120000">
              <SwitchContact name="SwitchContact" relocation="{relocation}" segment="{segment}"
                             contact_mode="{contact_mode}"/>
            </Timeout>
          </Fallback>
          <Timeout name="PushTimeout" msec="600000">
            <PushWithSwitching name="Push" relocation="{relocation}" segment="{segment}"
                               contact_mode="{contact_mode}" position_tolerance_m="0.05" yaw_tolerance_deg="5"/>
          </Timeout>
        </Sequence>
      </ForEachSegment>
      <Retreat name="Retreat" relocation="{relocation}" distance_m="0.4" contact_mode="{contact_mode}"/>
    </Sequence>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="Execute">
      <input_port name="deviation_m" type="float" default="0.15">how far a box may stray from its plan</input_port>
    </SubTree>
    <Action ID="ObserveWorld">
      <output_port name="world" type="World">observed robot and object poses</output_port>
    </Action>
    <Action ID="DecideDetourOrInteract">
      <input_port name="scene" type="Scene"/>
      <input_port name="world" type="World"/>
      <output_port name="plan" type="NamoPlan"/>
      <output_port name="strategy" type="str"/>
      <output_port name="hypothesis" type="Hypothesis"/>
      <output_port name="route" type="list[Pose2]"/>
    </Action>
    <Condition ID="IsStrategy">
      <input_port name="strategy" type="str"/>
      <input_port name="expected" type="str" default="navigation-only"/>
    </Condition>
    <Action ID="InferBlockers">
      <input_port name="scene" type="Scene"/>
      <input_port name="world" type="World"/>
      <input_port name="plan" type="NamoPlan"/>
      <output_port name="blockers" type="list[str]"/>
      <output_port name="reference" type="ReferencePath"/>
    </Action>
    <Action ID="PlanRelocation">
      <input_port name="scene" type="Scene"/>
      <input_port name="world" type="World"/>
      <input_port name="blockers" type="list[str]"/>
      <input_port name="reference" type="ReferencePath"/>
      <output_port name="relocations" type="list[Relocation]"/>
      <output_port name="route" type="list[Pose2]"/>
      <output_port name="hypothesis" type="Hypothesis"/>
      <output_port name="failure" type="RelocationFailure"/>
    </Action>
    <Action ID="ExpandDependenciesLLM">
      <input_port name="scene" type="Scene"/>
      <input_port name="world" type="World"/>
      <input_port name="blockers" type="list[str]"/>
      <input_port name="failure" type="RelocationFailure"/>
      <output_port name="relocations" type="list[Relocation]"/>
      <output_port name="route" type="list[Pose2]"/>
      <output_port name="hypothesis" type="Hypothesis"/>
      <inout_port name="llm_calls" type="int"/>
    </Action>
    <Condition ID="WorldConsistent">
      <input_port name="relocations" type="list[Relocation]"/>
      <input_port name="index" type="int"/>
      <input_port name="tolerance_m" type="float" default="0.15"/>
    </Condition>
    <Action ID="Navigate">
      <input_port name="route" type="list[Pose2]"/>
      <input_port name="goal" type="Pose2"/>
      <input_port name="position_tolerance_m" type="float" default="0.10"/>
      <input_port name="yaw_tolerance_deg" type="float" default="10.0"/>
    </Action>
    <Action ID="Approach">
      <input_port name="relocation" type="Relocation"/>
      <input_port name="position_tolerance_m" type="float" default="0.05"/>
    </Action>
    <Action ID="MakeContact">
      <input_port name="relocation" type="Relocation"/>
      <output_port name="contact_mode" type="ContactMode"/>
    </Action>
    <Action ID="PushWithSwitching">
      <input_port name="relocation" type="Relocation"/>
      <input_port name="segment" type="FaceSegment"/>
      <inout_port name="contact_mode" type="ContactMode"/>
      <input_port name="position_tolerance_m" type="float" default="0.05"/>
      <input_port name="yaw_tolerance_deg" type="float" default="5.0"/>
    </Action>
    <Action ID="SwitchContact">
      <input_port name="relocation" type="Relocation"/>
      <input_port name="segment" type="FaceSegment"/>
      <inout_port name="contact_mode" type="ContactMode"/>
    </Action>
    <Condition ID="IsOnSegmentFace">
      <input_port name="segment" type="FaceSegment"/>
      <input_port name="contact_mode" type="ContactMode"/>
    </Condition>
    <Action ID="Retreat">
      <input_port name="relocation" type="Relocation"/>
      <input_port name="distance_m" type="float" default="0.4"/>
      <output_port name="contact_mode" type="ContactMode"/>
    </Action>
    <Decorator ID="RateLimitedReplan">
      <input_port name="max_replans" type="int" default="3"/>
      <input_port name="min_interval_ms" type="int" default="0"/>
      <output_port name="replans" type="int"/>
    </Decorator>
    <Decorator ID="ForEachRelocation">
      <input_port name="relocations" type="list[Relocation]"/>
      <output_port name="relocation" type="Relocation"/>
      <output_port name="index" type="int"/>
    </Decorator>
    <Decorator ID="ForEachSegment">
      <input_port name="relocation" type="Relocation"/>
      <output_port name="segment" type="FaceSegment"/>
      <output_port name="index" type="int"/>
    </Decorator>
  </TreeNodesModel>
</root>
