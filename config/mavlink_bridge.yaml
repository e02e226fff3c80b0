# mavlink_bridge parameters: every one, at its default. docs/guide/mavlink.md "mavlink_bridge parameters"
# documents each.
# Generated from mavlink_bridge's PARAMETERS by `python -m drone_energy.nodes.params_files`: do not edit by hand.
# ros2 run drone_energy mavlink_bridge --ros-args -r __ns:=/drone_0 --params-file config/mavlink_bridge.yaml
# The defaults connect to ArduPilot SITL on tcp:127.0.0.1:5760.
/**:
  ros__parameters:
    # pymavlink connection: tcp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT, or a serial device
    connection: 'tcp:127.0.0.1:5760'
    # serial baud rate (serial devices only)
    baud: 115200
    # our MAVLink system id (an onboard computer shares the autopilot's)
    source_system: 1
    # our MAVLink component id (191: MAV_COMP_ID_ONBOARD_COMPUTER)
    source_component: 191
    # the autopilot's system id; 0: the first autopilot HEARTBEAT heard
    target_system: 0
    # mode map of the autopilot: arducopter, arduplane or px4 (pymavlink's maps); every configured mode is
    # checked against it at start
    vehicle: 'arducopter'
    # the autopilot is a simulator (SITL, the emulator): charge_method reset is meant for it
    simulator: false
    # s between our HEARTBEATs
    heartbeat_period: 1.0
    # s without an autopilot HEARTBEAT before the link counts as lost (TCP and serial are reopened, UDP keeps
    # listening)
    link_timeout: 3.0
    # s between attempts to open the connection
    reconnect_period: 1.0
    # Hz requested for BATTERY_STATUS, SYS_STATUS, GLOBAL_POSITION_INT, MISSION_CURRENT and HOME_POSITION
    # (SET_MESSAGE_INTERVAL)
    telemetry_rate: 2.0
    # s without battery telemetry on an up link before the streams are requested again
    telemetry_timeout: 5.0
    # BATTERY_STATUS id to use; -1: any
    battery_id: 0
    # pack capacity in Ah, for BatteryState.charge and capacity; 0: unknown
    capacity_ah: 0.0
    # BatteryState header.frame_id
    frame_id: ''
    # s of wall time per model step (set the belief_node's step_period to the same): battery_state is
    # published once per period, from the first battery message on, with the latest known reading of the
    # period (an all-NaN message if none); 0: publish every battery message
    step_period: 1.0
    # publish battery_state during a recharge cycle too (false: pause it, for a consumer that counts steps by
    # messages)
    publish_during_cycle: true
    # MAVLink 2 signing key file (64 hex digits or a passphrase); empty: no signing
    signing_key_file: ''
    # MAVLink 2 signing link id
    signing_link_id: 1
    # % points: a smaller recharge_cmd (or less room to full) is ignored and counted
    min_charge: 1.0
    # s after a completed cycle during which recharge_cmd is ignored and counted
    cooldown: 60.0
    # how to return: rtl (NAV_RETURN_TO_LAUNCH), land (NAV_LAND) or mode (DO_SET_MODE return_mode)
    return_method: 'rtl'
    # mode for return_method=mode (a name of the vehicle's map, e.g. SMART_RTL; PX4 RTL)
    return_mode: 'RTL'
    # m: charging happens only this close to home (home_is_site) or to a charging pad
    site_radius: 15.0
    # the autopilot's home (HOME_POSITION) is a charging site
    home_is_site: true
    # more charging sites, each 'lat,lon' in degrees; [''] (the default): none
    charging_pads: ['']
    # s to wait in HELD for charge_site_decision before the cycle fails
    decision_timeout: 600.0
    # external (charge_confirm from a pad or an operator), wait (the autopilot's gauge rises; an ArduPilot
    # analog monitor only after a battery swap, i.e. a reboot), or reset (MAV_CMD_BATTERY_RESET: simulators
    # only)
    charge_method: 'external'
    # BATTERY_RESET param1: bit i resets battery i
    battery_mask: 1
    # % points below the target that count as charged
    charge_tolerance: 2.0
    # after charging: none, or takeoff (ready to arm, resume_mode, arm, NAV_TAKEOFF, mission item)
    resume: 'none'
    # mode set before arming to resume (PX4: LOITER)
    resume_mode: 'GUIDED'
    # m above home to take off to (NAV_TAKEOFF param7; PX4 reads it above mean sea level, so vehicle px4 sends
    # home's AMSL altitude from HOME_POSITION plus this)
    takeoff_altitude: 10.0
    # mode set after takeoff (e.g. AUTO to go on with the mission); empty: none
    after_takeoff_mode: ''
    # the mode that flies the mission; empty: AUTO (ArduPilot) or MISSION (PX4)
    mission_mode: ''
    # before after_takeoff_mode = mission_mode, set the mission item the cycle interrupted
    # (MAV_CMD_DO_SET_MISSION_CURRENT)
    resume_mission: true
    # s to wait for the autopilot's pre-arm checks (SYS_STATUS) before arming
    ready_timeout: 120.0
    # ARM rounds after FAILED / TEMPORARILY_REJECTED, with a doubling backoff from retry_delay
    arm_attempts: 5
    # s, the longest ARM backoff
    backoff_max: 30.0
    # s from the takeoff ACK to 80 % of takeoff_altitude, before after_takeoff_mode
    climb_timeout: 60.0
    # s to wait for a COMMAND_ACK before re-sending
    ack_timeout: 1.5
    # sends of one command in all before the cycle fails
    max_attempts: 3
    # s before re-sending a TEMPORARILY_REJECTED command; the first ARM backoff
    retry_delay: 1.0
    # s from the return ACK until landed and disarmed
    land_timeout: 300.0
    # s to wait for the charge (a reading or a confirmation)
    charge_timeout: 3600.0
    # s between link polls
    poll_period: 0.02
