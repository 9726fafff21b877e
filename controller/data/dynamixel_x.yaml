# Client-side control table: ROBOTIS DYNAMIXEL X series, Protocol 2.0.
#
# Addresses, sizes and access are the values of the ROBOTIS e-manual control tables for XL330-M288,
# XC330-T288, XM430-W350 and XC430-W150/W240 (the rows this controller uses; the models share them,
# except that the XC430s have no current sensing: no Current Limit, Goal Current or current modes, and
# Present Load where the others have Present Current; their entries below say so).
# This file is the controller's own copy and is deliberately independent of firmware_sim's tables:
# tests/bus/test_bus_tables.py checks it against the manual values quoted in docs/design.md §5.
#
# register fields: address, size (bytes), access r|rw, area eeprom|ram,
#                  encoding unsigned (default) | twos_complement | sign_magnitude (+ sign_bit)
series: dynamixel_x
protocol: dynamixel
byte_order: little
registers:
  model_number:         {address: 0,   size: 2, access: r,  area: eeprom}
  firmware_version:     {address: 6,   size: 1, access: r,  area: eeprom}
  id:                   {address: 7,   size: 1, access: rw, area: eeprom}
  baud_rate:            {address: 8,   size: 1, access: rw, area: eeprom}
  return_delay:         {address: 9,   size: 1, access: rw, area: eeprom}   # x 2 us, factory 250
  drive_mode:           {address: 10,  size: 1, access: rw, area: eeprom}
  operating_mode:       {address: 11,  size: 1, access: rw, area: eeprom}
  homing_offset:        {address: 20,  size: 4, access: rw, area: eeprom, encoding: twos_complement}
  temperature_limit:    {address: 31,  size: 1, access: rw, area: eeprom}
  max_voltage_limit:    {address: 32,  size: 2, access: rw, area: eeprom}
  min_voltage_limit:    {address: 34,  size: 2, access: rw, area: eeprom}
  pwm_limit:            {address: 36,  size: 2, access: rw, area: eeprom}
  current_limit:        {address: 38,  size: 2, access: rw, area: eeprom}
  velocity_limit:       {address: 44,  size: 4, access: rw, area: eeprom}
  max_position_limit:   {address: 48,  size: 4, access: rw, area: eeprom}
  min_position_limit:   {address: 52,  size: 4, access: rw, area: eeprom}
  torque_enable:        {address: 64,  size: 1, access: rw, area: ram}
  led:                  {address: 65,  size: 1, access: rw, area: ram}
  status_return_level:  {address: 68,  size: 1, access: rw, area: ram}
  hardware_error:       {address: 70,  size: 1, access: r,  area: ram}
  goal_current:         {address: 102, size: 2, access: rw, area: ram, encoding: twos_complement}
  goal_velocity:        {address: 104, size: 4, access: rw, area: ram, encoding: twos_complement}
  profile_acceleration: {address: 108, size: 4, access: rw, area: ram}
  profile_velocity:     {address: 112, size: 4, access: rw, area: ram}
  goal_position:        {address: 116, size: 4, access: rw, area: ram, encoding: twos_complement}
  moving:               {address: 122, size: 1, access: r,  area: ram}
  present_pwm:          {address: 124, size: 2, access: r,  area: ram, encoding: twos_complement}
  present_current:      {address: 126, size: 2, access: r,  area: ram, encoding: twos_complement}
  present_velocity:     {address: 128, size: 4, access: r,  area: ram, encoding: twos_complement}
  present_position:     {address: 132, size: 4, access: r,  area: ram, encoding: twos_complement}
  present_voltage:      {address: 144, size: 2, access: r,  area: ram}
  present_temperature:  {address: 146, size: 1, access: r,  area: ram}

# Baud Rate register value -> bits per second (e-manual, address 8).
baud_rates: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000, 7: 4500000}

# Operating Mode register values (address 11).
operating_modes: {current: 0, velocity: 1, position: 3, extended_position: 4, current_position: 5, pwm: 16}

# Hardware Error Status bits (address 70); the alert bit (0x80) of every status packet says one is set.
error_bits: {0: voltage, 2: overheat, 3: encoder, 4: electrical_shock, 5: overload}

units:
  return_delay_us: 2.0          # Return Delay Time unit
  velocity_rpm: 0.229           # Present/Goal/Profile Velocity unit
  voltage_v: 0.1                # Present Input Voltage unit

models:
  XL330-M288:
    model_number: 1200
    ticks_per_rev: 4096
    position_range: [0, 4095]    # in Position mode
    current_unit_ma: 1.0         # e-manual: Present Current unit 1 mA
    stall_current_ma: 1470       # datasheet: 0.52 N.m, 1.47 A at 5.0 V
    stall_torque_nm: 0.52
    max_rpm: 103
    baud_codes: [0, 1, 2, 3, 4, 5, 6]
  XC330-T288:
    model_number: 1220
    ticks_per_rev: 4096
    position_range: [0, 4095]
    current_unit_ma: 1.0
    stall_current_ma: 800        # estimate: datasheet stall current at 12 V is about 0.8 A
    stall_torque_nm: 1.0         # docs/design.md §6 (about 1.0 N.m at 12 V)
    max_rpm: 71
    baud_codes: [0, 1, 2, 3, 4, 5, 6]
  XM430-W350:
    model_number: 1020
    ticks_per_rev: 4096
    position_range: [0, 4095]
    current_unit_ma: 2.69        # e-manual: Present Current unit 2.69 mA
    stall_current_ma: 2300       # datasheet: 4.1 N.m, 2.3 A at 12 V
    stall_torque_nm: 4.1
    max_rpm: 46
    baud_codes: [0, 1, 2, 3, 4, 5, 6, 7]
  XC430-W150:
    model_number: 1070
    ticks_per_rev: 4096
    position_range: [0, 4095]
    stall_current_ma: 1400       # e-manual: 1.6 N.m, 1.4 A at 12.0 V
    stall_torque_nm: 1.6
    max_rpm: 106
    baud_codes: [0, 1, 2, 3, 4, 5, 6, 7]
    without: [current_limit, goal_current, present_current]
    registers:
      present_load:     {address: 126, size: 2, access: r, area: ram, encoding: twos_complement}   # 0.1 %
    operating_modes: {velocity: 1, position: 3, extended_position: 4, pwm: 16}
    load_fraction: 0.001
  XC430-W240:                    # ORCA v2's wrist (orca-core: XC430-T240BB, model number 1080)
    model_number: 1080
    ticks_per_rev: 4096
    position_range: [0, 4095]
    stall_current_ma: 1400       # e-manual: 1.9 N.m, 1.4 A at 12.0 V
    stall_torque_nm: 1.9
    max_rpm: 70
    baud_codes: [0, 1, 2, 3, 4, 5, 6, 7]
    without: [current_limit, goal_current, present_current]
    registers:
      present_load:     {address: 126, size: 2, access: r, area: ram, encoding: twos_complement}   # 0.1 %
    operating_modes: {velocity: 1, position: 3, extended_position: 4, pwm: 16}
    load_fraction: 0.001
