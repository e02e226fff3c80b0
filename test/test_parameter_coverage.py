"""Every node parameter has a behaviour test: one that fails if the parameter stops doing what the docs say.

COVERAGE names, for each parameter of each node, the test that runs two (or more) values of it and
checks the documented difference. This module checks the table is complete (every declared
parameter, nothing else) and that each named test exists; the tests themselves run where they live.
test_node_parameters.py checks that the docs list what the running nodes declare.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from drone_energy.nodes import belief_node, charger_node, mavlink_bridge, recorder_node
from sim import sim_node

TEST_DIR = Path(__file__).resolve().parent
CYCLE = "test_params_mavlink_cycle.py"
LINK = "test_params_mavlink_node.py"
BELIEF = "test_params_belief_node.py"
SIM = "test_params_sim_node.py"
REC = "test_params_recorder_node.py"
CHG = "test_params_charger_node.py"
WAITS = f"{CYCLE}::test_each_wait_fails_after_its_timeout"

COVERAGE: dict[str, dict[str, str]] = {
    "belief_node": {
        "config": f"{BELIEF}::test_config_sets_the_model_the_filter_uses",
        "policy": f"{BELIEF}::test_policy_decides_and_a_new_one_applies_from_the_next_step",
        "step_period": f"{BELIEF}::test_step_period_numbers_the_steps",
        "mission_start": f"{BELIEF}::test_mission_start_fixes_step_0",
        "miss_after": f"{BELIEF}::test_miss_after_sets_the_watchdogs_deadline",
        "silence_steps": f"{BELIEF}::test_silence_steps_is_when_the_failsafe_starts",
        "max_age": f"{BELIEF}::test_max_age_rejects_late_readings",
        "max_gap_steps": f"{BELIEF}::test_max_gap_steps_bounds_how_far_ahead_a_reading_may_be",
        "max_lead_steps": f"{BELIEF}::test_max_lead_steps_rejects_stamps_ahead_of_the_stamp_clock",
        "resync_after": f"{BELIEF}::test_resync_after_readings_in_a_row_re_sync",
        "max_catchup_steps": f"{BELIEF}::test_max_catchup_steps_bounds_the_watchdogs_predict_only_steps",
        "after_horizon": f"{BELIEF}::test_after_horizon_decides_what_happens_from_step_T",
        # the warning itself, end to end: test_belief_faults.py::test_each_step_publishes_its_risk_and_warns_above_max_risk
        "max_risk": "test_belief_faults.py::test_max_risk_with_dp_solves_the_table_under_that_constraint",
        "battery_qos": f"{BELIEF}::test_battery_qos_and_qos_depth_configure_the_subscription",
        "qos_depth": f"{BELIEF}::test_battery_qos_and_qos_depth_configure_the_subscription",
        "ocv_cells": f"{BELIEF}::test_ocv_curve_decodes_a_voltage_only_reading",
        "ocv_percent": f"{BELIEF}::test_ocv_curve_decodes_a_voltage_only_reading",
        "ocv_cell_voltage": f"{BELIEF}::test_ocv_curve_decodes_a_voltage_only_reading",
        "ocv_margin": f"{BELIEF}::test_ocv_margin_accepts_voltages_just_beyond_the_curve",
        "diagnostics_period": f"{BELIEF}::test_diagnostics_period_is_the_status_timers_period_and_changes_at_run_time",
        "pad_client": f"{BELIEF}::test_pad_client_asks_for_a_pad_and_pad_rounds_makes_the_step_wait_for_its_round",
        "pad_timeout": "test_pad_client_node.py::test_without_a_charger_a_queued_drone_lands_after_pad_timeout",
        "pad_rounds": f"{BELIEF}::test_pad_client_asks_for_a_pad_and_pad_rounds_makes_the_step_wait_for_its_round",
    },
    "sim_node": {
        "drones": f"{SIM}::test_drones_and_namespace_prefix_name_the_topics",
        "namespace_prefix": f"{SIM}::test_drones_and_namespace_prefix_name_the_topics",
        "seed": f"{SIM}::test_seed_and_steps_choose_the_draws",
        "config": f"{SIM}::test_config_sets_the_model",
        "steps": f"{SIM}::test_seed_and_steps_choose_the_draws",
        "mode": f"{SIM}::test_mode_free_steps_at_rate",
        "rate": f"{SIM}::test_mode_free_steps_at_rate",
        "step_period": f"{SIM}::test_start_stamp_and_step_period_stamp_the_readings",
        "start_stamp": f"{SIM}::test_start_stamp_and_step_period_stamp_the_readings",
        "step_timeout": "test_ros_runtime.py::test_a_silent_drone_stalls_each_step_only_for_silent_timeout",
        "silent_timeout": "test_ros_runtime.py::test_a_silent_drone_stalls_each_step_only_for_silent_timeout",
        "resend_after": f"{SIM}::test_resend_after_re_sends_a_silent_drones_reading",
        "wait_for_nodes": f"{SIM}::test_wait_for_nodes_is_how_long_start_up_waits",
        "reset_nodes": f"{SIM}::test_reset_nodes_calls_each_drones_reset_mission_before_step_0",
        "extra_subscribers": f"{SIM}::test_extra_subscribers_and_extra_battery_subscribers_hold_step_0",
        "extra_battery_subscribers": f"{SIM}::test_extra_subscribers_and_extra_battery_subscribers_hold_step_0",
        "start_topic": f"{SIM}::test_start_topic_holds_step_0_until_its_message",
        "result_file": "test_ros_runtime.py::test_lockstep_mission_costs_equal_the_offline_evaluator",
        "ack_timeout": f"{SIM}::test_ack_timeout_bounds_the_wait_at_the_end",
        "ocv_cells": f"{SIM}::test_ocv_parameters_give_the_voltage_field",
        "ocv_percent": f"{SIM}::test_ocv_parameters_give_the_voltage_field",
        "ocv_cell_voltage": f"{SIM}::test_ocv_parameters_give_the_voltage_field",
        "pads": f"{SIM}::test_pads_makes_the_batteries_follow_each_drones_pad_mode",
    },
    "recorder_node": {
        "output": f"{REC}::test_output_is_the_bag_directory",
        "topics": f"{REC}::test_topics_and_exclude_choose_what_is_recorded",
        "exclude": f"{REC}::test_topics_and_exclude_choose_what_is_recorded",
        "poll_period": f"{REC}::test_poll_period_and_flush_period_are_the_timers_periods",
        "flush_period": f"{REC}::test_poll_period_and_flush_period_are_the_timers_periods",
        "chunk_size": f"{REC}::test_chunk_size_is_the_bytes_per_chunk",
        "compression": f"{REC}::test_compression_compresses_the_chunks",
        "max_bag_size": f"{REC}::test_max_bag_size_and_max_bag_duration_split_the_files",
        "max_bag_duration": f"{REC}::test_max_bag_size_and_max_bag_duration_split_the_files",
        "min_free_mb": f"{REC}::test_min_free_mb_refuses_to_start_without_that_much_space",
        "queue_depth": f"{REC}::test_queue_depth_is_each_subscriptions_keep_last_depth",
        "expect_drones": f"{REC}::test_expect_drones_and_namespace_prefix_subscribe_before_any_publisher",
        "namespace_prefix": f"{REC}::test_expect_drones_and_namespace_prefix_subscribe_before_any_publisher",
        "status_file": f"{REC}::test_status_file_says_when_a_subscription_is_matched",
    },
    "mavlink_bridge": {
        "connection": "test_mavlink_bridge.py::test_recharge_cycle_with_faults_over_udp",  # tcp, udp, serial: all run
        "baud": f"{LINK}::test_baud_is_the_serial_ports_speed",
        "source_system": f"{LINK}::test_source_system_and_source_component_are_our_ids",
        "source_component": f"{LINK}::test_source_system_and_source_component_are_our_ids",
        "target_system": f"{LINK}::test_target_system_is_who_we_command",
        "vehicle": f"{CYCLE}::test_vehicle_chooses_the_mode_map_every_mode_is_checked_against",
        "simulator": f"{LINK}::test_simulator_says_whether_charge_method_reset_is_meant",
        "heartbeat_period": f"{LINK}::test_heartbeat_period_is_our_heartbeats_spacing",
        "link_timeout": f"{LINK}::test_link_timeout_is_the_silence_before_the_link_is_lost",
        "reconnect_period": f"{LINK}::test_reconnect_period_is_the_wait_between_attempts",
        "telemetry_rate": f"{LINK}::test_telemetry_rate_is_the_requested_message_interval",
        "telemetry_timeout": f"{LINK}::test_telemetry_timeout_re_requests_silent_streams",
        "battery_id": f"{LINK}::test_battery_id_chooses_the_battery",
        "capacity_ah": f"{LINK}::test_capacity_ah_gives_charge_and_capacity",
        "frame_id": f"{LINK}::test_frame_id_is_the_headers_frame_id",
        "step_period": f"{LINK}::test_step_period_publishes_once_per_period_with_the_latest_reading",
        "publish_during_cycle": f"{LINK}::test_publish_during_cycle_pauses_battery_state_in_a_cycle",
        "signing_key_file": f"{LINK}::test_signing_link_id_is_in_every_signed_message",
        "signing_link_id": f"{LINK}::test_signing_link_id_is_in_every_signed_message",
        "min_charge": f"{CYCLE}::test_min_charge_ignores_smaller_commands",
        "cooldown": f"{CYCLE}::test_cooldown_ignores_commands_after_a_completed_cycle",
        "return_method": f"{CYCLE}::test_return_method_and_return_mode_choose_the_return_command",
        "return_mode": f"{CYCLE}::test_return_mode_is_the_mode_set_with_return_method_mode",
        "site_radius": f"{CYCLE}::test_site_radius_is_how_close_to_home_counts_as_the_site",
        "home_is_site": f"{CYCLE}::test_home_is_site_makes_home_a_charging_site",
        "charging_pads": f"{CYCLE}::test_charging_pads_are_more_charging_sites",
        "decision_timeout": WAITS,
        "charge_method": f"{CYCLE}::test_charge_method_decides_how_the_charge_comes",
        "battery_mask": f"{CYCLE}::test_battery_mask_is_battery_reset_param1",
        "charge_tolerance": f"{CYCLE}::test_charge_tolerance_is_how_far_below_the_target_counts_as_charged",
        "resume": f"{CYCLE}::test_resume_takeoff_flies_again_after_the_charge",
        "resume_mode": f"{CYCLE}::test_resume_mode_is_set_before_arming",
        "takeoff_altitude": f"{CYCLE}::test_takeoff_altitude_is_nav_takeoff_param7_and_the_climb_target",
        "after_takeoff_mode": f"{CYCLE}::test_after_takeoff_mode_is_set_after_the_climb",
        "mission_mode": f"{CYCLE}::test_mission_mode_is_the_mode_whose_item_is_resumed",
        "resume_mission": f"{CYCLE}::test_resume_mission_sets_the_interrupted_item_first",
        "ready_timeout": WAITS,
        "arm_attempts": f"{CYCLE}::test_arm_attempts_is_the_number_of_arm_rounds",
        "backoff_max": f"{CYCLE}::test_backoff_max_caps_the_doubling_arm_backoff",
        "climb_timeout": WAITS,
        "ack_timeout": f"{CYCLE}::test_ack_timeout_is_the_wait_before_a_re_send",
        "max_attempts": f"{CYCLE}::test_max_attempts_bounds_the_sends_of_one_command",
        "retry_delay": f"{CYCLE}::test_retry_delay_is_the_wait_after_temporarily_rejected",
        "land_timeout": WAITS,
        "charge_timeout": WAITS,
        "poll_period": f"{LINK}::test_poll_period_is_the_link_poll_timers_period",
    },
    "charger_node": {
        "pads": f"{CHG}::test_pads_is_how_many_pads_are_granted",
        "allocator": f"{CHG}::test_allocator_orders_the_queue",
        "lease_timeout": f"{CHG}::test_lease_timeout_reclaims_a_silent_holders_pad",
        "request_timeout": f"{CHG}::test_request_timeout_drops_a_silent_queued_drone",
        "tick_period": f"{CHG}::test_tick_period_and_status_period_are_the_timers_periods",
        "status_period": f"{CHG}::test_tick_period_and_status_period_are_the_timers_periods",
        "config": f"{CHG}::test_config_sets_the_model_of_the_risk",
        "drones": f"{CHG}::test_drones_grants_in_rounds_once_all_have_reported",
        "round_timeout": f"{CHG}::test_round_timeout_closes_a_round_without_the_missing_drones",
    },
}

TABLES = {"belief_node": belief_node.PARAMETERS, "sim_node": sim_node.PARAMETERS,
          "recorder_node": recorder_node.PARAMETERS, "mavlink_bridge": mavlink_bridge.PARAMETERS,
          "charger_node": charger_node.PARAMETERS}


def _tests_in(file: str) -> set[str]:
    tree = ast.parse((TEST_DIR / file).read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef) and n.name.startswith("test_")}


@pytest.mark.parametrize("node", sorted(TABLES))
def test_every_parameter_has_a_behaviour_test_that_exists(node):
    declared = {p.name for p in TABLES[node]}
    assert set(COVERAGE[node]) == declared, (f"{node}: no behaviour test named for {sorted(declared - set(COVERAGE[node]))}"
                                             f"; named but not declared {sorted(set(COVERAGE[node]) - declared)}")
    for name, ref in COVERAGE[node].items():
        file, test = ref.split("::")
        assert test in _tests_in(file), f"{node}.{name}: {ref} does not exist"

