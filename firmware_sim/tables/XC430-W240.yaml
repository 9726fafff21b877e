# Device-side control table of the ROBOTIS DYNAMIXEL XC430-W240-T (Protocol 2.0), after the ROBOTIS
# e-manual (emanual.robotis.com/docs/en/dxl/x/xc430-w240/): ORCA v2's wrist servo (orca-core names it
# XC430-T240BB, model number 1080). The XC430 senses no current: it has no Current Limit (38), no
# Goal Current (102) and no current modes, Present Load (126, 0.1 %) where the XM430 has Present
# Current, and PWM Limit (36) bounds its force. One row per register:
#   addr, size (bytes), access R|RW, area eeprom|ram, default, min, max (raw register units),
#   signed: true for two's-complement values.
# `physics` holds the motor numbers the emulator's servo model uses; "estimate" marks values that are
# not from the datasheet.
model: XC430-W240
protocol: dynamixel
model_number: 1080
model_information: 0
firmware_version: 47            # estimate
byte_order: little
baud_rates: {0: 9600, 1: 57600, 2: 115200, 3: 1000000, 4: 2000000, 5: 3000000, 6: 4000000}
operating_modes: {velocity: 1, position: 3, extended_position: 4, pwm: 16}
physics:
  ticks_per_rev: 4096
  position_center: 2048          # present position at power-on when no hand is attached
  max_rpm: 70                    # no-load speed at 12 V (e-manual)
  stall_torque_nm: 1.9           # at 12 V (e-manual)
  stall_current_ma: 1400         # at 12 V (e-manual)
  nominal_voltage_v: 12.0
  velocity_unit_rpm: 0.229
  acceleration_unit_rpm2: 214.577
  current_unit_ma: 1.0           # no current register (the servo model wants a unit)
  voltage_unit_v: 0.1
  ambient_c: 25.0
  thermal_rise_at_stall_c: 80.0  # estimate: steady-state winding rise at continuous stall current
  thermal_time_constant_s: 60.0  # estimate
  overload_fraction: 0.9         # estimate: load above 90% of stall torque counts as overload
  overload_time_s: 1.0           # estimate: sustained that long latches the Overload bit
  backdrive_fraction: 0.25       # estimate: torque (fraction of stall) that back-drives a limp gearbox
  boot_time_s: 0.05              # estimate: no replies for this long after REBOOT
registers:
  model_number:          {addr: 0,   size: 2, access: R,  area: eeprom, default: 1080}
  model_information:     {addr: 2,   size: 4, access: R,  area: eeprom, default: 0}
  firmware_version:      {addr: 6,   size: 1, access: R,  area: eeprom, default: 47}
  id:                    {addr: 7,   size: 1, access: RW, area: eeprom, default: 1,    min: 0, max: 252}
  baud_rate:             {addr: 8,   size: 1, access: RW, area: eeprom, default: 1,    min: 0, max: 6}
  return_delay_time:     {addr: 9,   size: 1, access: RW, area: eeprom, default: 250,  min: 0, max: 254}
  drive_mode:            {addr: 10,  size: 1, access: RW, area: eeprom, default: 0,    min: 0, max: 13}
  operating_mode:        {addr: 11,  size: 1, access: RW, area: eeprom, default: 3,    choices: [1, 3, 4, 16]}
  secondary_id:          {addr: 12,  size: 1, access: RW, area: eeprom, default: 255,  min: 0, max: 255}
  protocol_type:         {addr: 13,  size: 1, access: RW, area: eeprom, default: 2,    choices: [2]}
  homing_offset:         {addr: 20,  size: 4, access: RW, area: eeprom, default: 0,    min: -1044479, max: 1044479, signed: true}
  moving_threshold:      {addr: 24,  size: 4, access: RW, area: eeprom, default: 10,   min: 0, max: 1023}
  temperature_limit:     {addr: 31,  size: 1, access: RW, area: eeprom, default: 80,   min: 0, max: 100}
  max_voltage_limit:     {addr: 32,  size: 2, access: RW, area: eeprom, default: 160,  min: 60, max: 160}
  min_voltage_limit:     {addr: 34,  size: 2, access: RW, area: eeprom, default: 60,   min: 60, max: 160}
  pwm_limit:             {addr: 36,  size: 2, access: RW, area: eeprom, default: 885,  min: 0, max: 885}
  velocity_limit:        {addr: 44,  size: 4, access: RW, area: eeprom, default: 306,  min: 0, max: 1023}
  max_position_limit:    {addr: 48,  size: 4, access: RW, area: eeprom, default: 4095, min: 0, max: 4095}
  min_position_limit:    {addr: 52,  size: 4, access: RW, area: eeprom, default: 0,    min: 0, max: 4095}
  startup_configuration: {addr: 60,  size: 1, access: RW, area: eeprom, default: 0,    min: 0, max: 3}
  shutdown:              {addr: 63,  size: 1, access: RW, area: eeprom, default: 52,   min: 0, max: 255}
  torque_enable:         {addr: 64,  size: 1, access: RW, area: ram,    default: 0,    min: 0, max: 1}
  led:                   {addr: 65,  size: 1, access: RW, area: ram,    default: 0,    min: 0, max: 1}
  status_return_level:   {addr: 68,  size: 1, access: RW, area: ram,    default: 2,    min: 0, max: 2}
  registered_instruction: {addr: 69, size: 1, access: R,  area: ram,    default: 0}
  hardware_error_status: {addr: 70,  size: 1, access: R,  area: ram,    default: 0}
  velocity_i_gain:       {addr: 76,  size: 2, access: RW, area: ram,    default: 1920, min: 0, max: 16383}
  velocity_p_gain:       {addr: 78,  size: 2, access: RW, area: ram,    default: 100,  min: 0, max: 16383}
  position_d_gain:       {addr: 80,  size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 16383}
  position_i_gain:       {addr: 82,  size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 16383}
  position_p_gain:       {addr: 84,  size: 2, access: RW, area: ram,    default: 700,  min: 0, max: 16383}
  feedforward_2nd_gain:  {addr: 88,  size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 16383}
  feedforward_1st_gain:  {addr: 90,  size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 16383}
  bus_watchdog:          {addr: 98,  size: 1, access: RW, area: ram,    default: 0,    min: 0, max: 127}
  goal_pwm:              {addr: 100, size: 2, access: RW, area: ram,    default: 0,    min: -885, max: 885, signed: true, limit: pwm_limit}
  goal_velocity:         {addr: 104, size: 4, access: RW, area: ram,    default: 0,    min: -1023, max: 1023, signed: true, limit: velocity_limit}
  profile_acceleration:  {addr: 108, size: 4, access: RW, area: ram,    default: 0,    min: 0, max: 32767}
  profile_velocity:      {addr: 112, size: 4, access: RW, area: ram,    default: 0,    min: 0, max: 32767}
  goal_position:         {addr: 116, size: 4, access: RW, area: ram,    default: 0,    min: -1048575, max: 1048575, signed: true}
  realtime_tick:         {addr: 120, size: 2, access: R,  area: ram,    default: 0}
  moving:                {addr: 122, size: 1, access: R,  area: ram,    default: 0}
  moving_status:         {addr: 123, size: 1, access: R,  area: ram,    default: 0}
  present_pwm:           {addr: 124, size: 2, access: R,  area: ram,    default: 0,    signed: true}
  present_load:          {addr: 126, size: 2, access: R,  area: ram,    default: 0,    min: -1000, max: 1000, signed: true}
  present_velocity:      {addr: 128, size: 4, access: R,  area: ram,    default: 0,    signed: true}
  present_position:      {addr: 132, size: 4, access: R,  area: ram,    default: 0,    signed: true}
  velocity_trajectory:   {addr: 136, size: 4, access: R,  area: ram,    default: 0,    signed: true}
  position_trajectory:   {addr: 140, size: 4, access: R,  area: ram,    default: 0,    signed: true}
  present_input_voltage: {addr: 144, size: 2, access: R,  area: ram,    default: 120}
  present_temperature:   {addr: 146, size: 1, access: R,  area: ram,    default: 25}
  backup_ready:          {addr: 147, size: 1, access: R,  area: ram,    default: 0}
table_size: 256                  # indirect address/data area (168..) reads as zero in the emulator
