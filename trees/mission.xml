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
        <ObserveWorld name="ObserveWorld" world="{world}"
                      error_code="{observe_error_code}" error_msg="{observe_error_msg}"/>
        <SubTree ID="Plan" _autoremap="true"/>
        <SubTree ID="Execute" _autoremap="true"/>
      </Sequence>
    </RateLimitedReplan>
  </BehaviorTree>

  <BehaviorTree ID="Plan">
    <Sequence name="Plan">
      <DecideDetourOrInteract name="DecideDetourOrInteract" scene="{scene}" world="{world}" plan="{plan}"
                              strategy="{strategy}" hypothesis="{hypothesis}" route="{route}"
                              error_code="{plan_error_code}" error_msg="{plan_error_msg}"/>
      <Fallback name="DetourOrRelocate">
        <IsStrategy name="IsNavigationOnly" strategy="{strategy}" expected="navigation-only"/>
        <Sequence name="Interact">
          <InferBlockers name="InferBlockers" scene="{scene}" world="{world}" plan="{plan}" blockers="{blockers}"
                         reference="{reference}" error_code="{plan_error_code}" error_msg="{plan_error_msg}"/>
          <Fallback name="RelocationPlanning">
            <PlanRelocation name="PlanRelocation" scene="{scene}" world="{world}" blockers="{blockers}"
                            reference="{reference}" relocations="{relocations}" route="{route}" hypothesis="{hypothesis}"
                            failure="{relocation_failure}"
                            error_code="{plan_error_code}" error_msg="{plan_error_msg}"/>
            <ExpandDependenciesLLM name="LLMDependencyExpansion" scene="{scene}" world="{world}"
                                   blockers="{blockers}" failure="{relocation_failure}"
                                   relocations="{relocations}" route="{route}" hypothesis="{hypothesis}"
                                   llm_calls="{llm_calls}"
                                   error_code="{plan_error_code}" error_msg="{plan_error_msg}"/>
          </Fallback>
        </Sequence>
      </Fallback>
    </Sequence>
  </BehaviorTree>

  <BehaviorTree ID="Execute">
    <ReactiveSequence name="MonitoredExecution">
      <WorldConsistent name="WorldConsistent" relocations="{relocations}" index="{relocation_index}"
                       tolerance_m="{deviation_m}" strategy="{strategy}" world="{world}"
                       contact_mode="{contact_mode}" deviation="{last_deviation}"/>
      <IfThenElse name="DetourOrInteract">
        <IsStrategy name="ExecuteNavigationOnly" strategy="{strategy}" expected="navigation-only"/>
        <Navigate name="NavigateDetour" route="{route}" goal="{goal}"
                  error_code="{navigate_error_code}" error_msg="{navigate_error_msg}"/>
        <Sequence name="RelocateThenNavigate">
          <ForEachRelocation name="ForEachRelocation" relocations="{relocations}" relocation="{relocation}"
                             index="{relocation_index}">
            <SubTree ID="Relocate" _autoremap="true"/>
          </ForEachRelocation>
          <Navigate name="NavigateToGoal" route="{route}" goal="{goal}"
                    error_code="{navigate_error_code}" error_msg="{navigate_error_msg}"/>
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
        <Approach name="Approach" relocation="{relocation}" context="{push_context}"
                  position_tolerance_m="0.05" error_code="{push_error_code}" error_msg="{push_error_msg}"/>
      </Timeout>
      <RetryUntilSuccessful name="ContactRetry" num_attempts="2">
        <MakeContact name="MakeContact" relocation="{relocation}" context="{push_context}"
                     contact_mode="{contact_mode}"
                     error_code="{push_error_code}" error_msg="{push_error_msg}"/>
      </RetryUntilSuccessful>
      <ForEachSegment name="ForEachSegment" relocation="{relocation}" segment="{segment}" index="{segment_index}">
        <Sequence name="PushSegment">
          <Fallback name="ContactOnSegmentFace">
            <IsOnSegmentFace name="OnSegmentFace" segment="{segment}" contact_mode="{contact_mode}"/>
            <Timeout name="SwitchTimeout" msec="120000">
              <SwitchContact name="SwitchContact" relocation="{relocation}" context="{push_context}" segment="{segment}"
                             contact_mode="{contact_mode}"
                             error_code="{push_error_code}" error_msg="{push_error_msg}"/>
            </Timeout>
          </Fallback>
          <Timeout name="PushTimeout" msec="600000">
            <PushWithSwitching name="Push" relocation="{relocation}" context="{push_context}" segment="{segment}"
                               contact_mode="{contact_mode}" position_tolerance_m="0.05" yaw_tolerance_deg="5"
                               error_code="{push_error_code}" error_msg="{push_error_msg}"/>
          </Timeout>
        </Sequence>
      </ForEachSegment>
      <Retreat name="Retreat" relocation="{relocation}" context="{push_context}" distance_m="0.4"
               contact_mode="{contact_mode}" error_code="{push_error_code}" error_msg="{push_error_msg}"/>
    </Sequence>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="Execute">
      <input_port name="deviation_m" type="float" default="0.15"/>
    </SubTree>
    <Decorator ID="RateLimitedReplan">
      <input_port name="max_replans" type="int" default="3">replans allowed per activation</input_port>
      <input_port name="min_interval_ms" type="int" default="0">minimum time between (re)starts (ms)</input_port>
      <output_port name="replans" type="int" default="{replans}">replan counter</output_port>
    </Decorator>
    <Action ID="ObserveWorld">
      <output_port name="world" type="World" default="{world}">observed robot and object poses</output_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Action ID="DecideDetourOrInteract">
      <input_port name="scene" type="Scene" default="{scene}"/>
      <input_port name="world" type="World" default="{world}"/>
      <output_port name="plan" type="NamoPlan" default="{plan}"/>
      <output_port name="strategy" type="str" default="{strategy}"/>
      <output_port name="hypothesis" type="Hypothesis" default="{hypothesis}"/>
      <output_port name="route" type="list[Pose2]" default="{route}"/>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Condition ID="IsStrategy">
      <input_port name="strategy" type="str" default="{strategy}"/>
      <input_port name="expected" type="str" default="navigation-only"/>
    </Condition>
    <Action ID="InferBlockers">
      <input_port name="scene" type="Scene" default="{scene}"/>
      <input_port name="world" type="World" default="{world}"/>
      <input_port name="plan" type="NamoPlan" default="{plan}"/>
      <output_port name="blockers" type="list[str]" default="{blockers}"/>
      <output_port name="reference" type="ReferencePath" default="{reference}"/>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Action ID="PlanRelocation">
      <input_port name="scene" type="Scene" default="{scene}"/>
      <input_port name="world" type="World" default="{world}"/>
      <input_port name="blockers" type="list[str]" default="{blockers}"/>
      <input_port name="reference" type="ReferencePath" default="{reference}"/>
      <output_port name="relocations" type="list[Relocation]" default="{relocations}"/>
      <output_port name="route" type="list[Pose2]" default="{route}"/>
      <output_port name="hypothesis" type="Hypothesis" default="{hypothesis}"/>
      <output_port name="failure" type="RelocationFailure" default="{relocation_failure}"/>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Action ID="ExpandDependenciesLLM">
      <input_port name="scene" type="Scene" default="{scene}"/>
      <input_port name="world" type="World" default="{world}"/>
      <input_port name="blockers" type="list[str]" default="{blockers}"/>
      <input_port name="failure" type="RelocationFailure" default="{relocation_failure}"/>
      <output_port name="relocations" type="list[Relocation]" default="{relocations}"/>
      <output_port name="route" type="list[Pose2]" default="{route}"/>
      <output_port name="hypothesis" type="Hypothesis" default="{hypothesis}"/>
      <inout_port name="llm_calls" type="int" default="{llm_calls}"/>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Condition ID="WorldConsistent">
      <input_port name="relocations" type="list[Relocation]" default="{relocations}">the plan being executed</input_port>
      <input_port name="index" type="int" default="{relocation_index}">relocations done so far</input_port>
      <input_port name="tolerance_m" type="float" default="0.15">allowed deviation of not-yet-moved objects</input_port>
      <input_port name="strategy" type="str" default="{strategy}">the decided strategy (navigation-only: no relocations)</input_port>
      <input_port name="world" type="World" default="{world}">the world observed when planning (expected poses)</input_port>
      <input_port name="contact_mode" type="ContactMode" default="{contact_mode}">set while the current box is pushed</input_port>
      <output_port name="deviation" type="str" default="{last_deviation}">why the world deviates (written on FAILURE)</output_port>
    </Condition>
    <Action ID="Navigate">
      <input_port name="route" type="list[Pose2]" default="{route}">base route to follow (last pose = target)</input_port>
      <input_port name="goal" type="Pose2" default="{goal}">final pose when the route is empty</input_port>
      <input_port name="position_tolerance_m" type="float" default="0.1">goal position tolerance</input_port>
      <input_port name="yaw_tolerance_deg" type="float" default="10.0">goal heading tolerance</input_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Decorator ID="ForEachRelocation">
      <input_port name="relocations" type="list[Relocation]" default="{relocations}">relocations in execution order</input_port>
      <output_port name="relocation" type="Relocation" default="{relocation}">current relocation</output_port>
      <output_port name="index" type="int" default="{relocation_index}">current index</output_port>
    </Decorator>
    <Action ID="Approach">
      <input_port name="relocation" type="Relocation" default="{relocation}">the relocation being executed</input_port>
      <input_port name="position_tolerance_m" type="float" default="0.05">approach pose tolerance</input_port>
      <inout_port name="context" type="PushContext" default="{push_context}">pushing state shared by the skills of one relocation (made on first use)</inout_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Action ID="MakeContact">
      <input_port name="relocation" type="Relocation" default="{relocation}">the relocation being executed</input_port>
      <output_port name="contact_mode" type="ContactMode" default="{contact_mode}">established (face, anchor)</output_port>
      <inout_port name="context" type="PushContext" default="{push_context}">pushing state shared by the skills of one relocation (made on first use)</inout_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Decorator ID="ForEachSegment">
      <input_port name="relocation" type="Relocation" default="{relocation}">the relocation being executed</input_port>
      <output_port name="segment" type="FaceSegment" default="{segment}">current face segment</output_port>
      <output_port name="index" type="int" default="{segment_index}">current segment index</output_port>
    </Decorator>
    <Condition ID="IsOnSegmentFace">
      <input_port name="segment" type="FaceSegment" default="{segment}">the face segment to push</input_port>
      <input_port name="contact_mode" type="ContactMode" default="{contact_mode}">the pusher's current contact mode</input_port>
    </Condition>
    <Action ID="SwitchContact">
      <input_port name="relocation" type="Relocation" default="{relocation}">the relocation being executed</input_port>
      <input_port name="segment" type="FaceSegment" default="{segment}">the face segment (unset: the whole relocation, or the next planned face)</input_port>
      <inout_port name="contact_mode" type="ContactMode" default="{contact_mode}">mode to leave / mode reached</inout_port>
      <inout_port name="context" type="PushContext" default="{push_context}">pushing state shared by the skills of one relocation (made on first use)</inout_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Action ID="PushWithSwitching">
      <input_port name="relocation" type="Relocation" default="{relocation}">the relocation being executed</input_port>
      <input_port name="segment" type="FaceSegment" default="{segment}">the face segment (unset: the whole relocation, or the next planned face)</input_port>
      <inout_port name="contact_mode" type="ContactMode" default="{contact_mode}">current contact mode</inout_port>
      <input_port name="position_tolerance_m" type="float" default="0.05">object target position tolerance</input_port>
      <input_port name="yaw_tolerance_deg" type="float" default="5.0">object target yaw tolerance</input_port>
      <inout_port name="context" type="PushContext" default="{push_context}">pushing state shared by the skills of one relocation (made on first use)</inout_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
    <Action ID="Retreat">
      <input_port name="relocation" type="Relocation" default="{relocation}">the relocation being executed</input_port>
      <input_port name="distance_m" type="float" default="0.4">how far to back off from the object</input_port>
      <output_port name="contact_mode" type="ContactMode" default="{contact_mode}">cleared (None)</output_port>
      <inout_port name="context" type="PushContext" default="{push_context}">pushing state shared by the skills of one relocation (made on first use)</inout_port>
      <output_port name="error_code" type="int">why the leaf failed (namo_bt.bt.failure.ErrorCode; 0 on success)</output_port>
      <output_port name="error_msg" type="str">the failure reason ('' on success)</output_port>
    </Action>
  </TreeNodesModel>
</root>
