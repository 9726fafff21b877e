# Device-side control table of the Feetech SCS0009, after Feetech's SCSCL memory table. 10-bit
# position (0..1023). Values are raw register units. Words are big-endian (high byte at the lower
# address; model number 1284 = bytes 05 04 at address 3): the byte order is this model's, set here,
# and the evidence for it is in docs/scs0009-byte-order.md.
# "estimate" marks values not taken from a datasheet. The SCS series' rules: one position mode (no
# mode register, no extended/multi-turn mode), no current sensing (no Present Current), no torque
# limit in RAM (only the EEPROM Max Torque at 16).
model: SCS0009
protocol: feetech
model_number: 1284
firmware_version: 1               # estimate
byte_order: big
baud_rates: {0: 1000000, 1: 500000, 2: 250000, 3: 128000, 4: 115200, 5: 76800, 6: 57600, 7: 38400}
operating_modes: {position: 0}
physics:
  ticks_per_rev: 1229              # estimate: 1024 ticks over ~300 degrees
  position_center: 512
  max_rpm: 100                     # estimate: ~0.1 s/60 degrees at 6 V
  stall_torque_nm: 0.23            # estimate: 2.3 kg·cm
  stall_current_ma: 800            # estimate
  nominal_voltage_v: 6.0
  velocity_unit_rpm: 0.0488        # estimate: 1 step/s = 60/1229 rpm
  acceleration_unit_rpm2: 1.0      # SCS has no acceleration register
  current_unit_ma: 6.5             # estimate
  voltage_unit_v: 0.1
  ambient_c: 25.0
  thermal_rise_at_stall_c: 80.0    # estimate
  thermal_time_constant_s: 40.0    # estimate
  backdrive_fraction: 0.25         # estimate
  boot_time_s: 0.05                # estimate
registers:
  firmware_major:        {addr: 0,  size: 1, access: R,  area: eeprom, default: 1}
  firmware_minor:        {addr: 1,  size: 1, access: R,  area: eeprom, default: 0}
  model_number:          {addr: 3,  size: 2, access: R,  area: eeprom, default: 1284}
  id:                    {addr: 5,  size: 1, access: RW, area: eeprom, default: 1,    min: 0, max: 253}
  baud_rate:             {addr: 6,  size: 1, access: RW, area: eeprom, default: 0,    min: 0, max: 7}
  return_delay_time:     {addr: 7,  size: 1, access: RW, area: eeprom, default: 0,    min: 0, max: 254}
  status_return_level:   {addr: 8,  size: 1, access: RW, area: eeprom, default: 1,    min: 0, max: 1}
  min_position_limit:    {addr: 9,  size: 2, access: RW, area: eeprom, default: 0,    min: 0, max: 1023}
  max_position_limit:    {addr: 11, size: 2, access: RW, area: eeprom, default: 1023, min: 0, max: 1023}
  temperature_limit:     {addr: 13, size: 1, access: RW, area: eeprom, default: 70,   min: 0, max: 100}
  max_voltage_limit:     {addr: 14, size: 1, access: RW, area: eeprom, default: 80,   min: 0, max: 254}
  min_voltage_limit:     {addr: 15, size: 1, access: RW, area: eeprom, default: 40,   min: 0, max: 254}
  max_torque_limit:      {addr: 16, size: 2, access: RW, area: eeprom, default: 1000, min: 0, max: 1000}
  unloading_condition:   {addr: 19, size: 1, access: RW, area: eeprom, default: 37,   min: 0, max: 254}
  led_alarm_condition:   {addr: 20, size: 1, access: RW, area: eeprom, default: 37,   min: 0, max: 254}
  p_coefficient:         {addr: 21, size: 1, access: RW, area: eeprom, default: 15,   min: 0, max: 254}
  d_coefficient:         {addr: 22, size: 1, access: RW, area: eeprom, default: 0,    min: 0, max: 254}
  i_coefficient:         {addr: 23, size: 1, access: RW, area: eeprom, default: 0,    min: 0, max: 254}
  minimum_startup_force: {addr: 24, size: 2, access: RW, area: eeprom, default: 0,    min: 0, max: 1000}
  cw_dead_zone:          {addr: 26, size: 1, access: RW, area: eeprom, default: 1,    min: 0, max: 32}
  ccw_dead_zone:         {addr: 27, size: 1, access: RW, area: eeprom, default: 1,    min: 0, max: 32}
  overload_torque:       {addr: 36, size: 1, access: RW, area: eeprom, default: 80,   min: 0, max: 100}   # estimate: SCS layout differs
  protection_time:       {addr: 35, size: 1, access: RW, area: eeprom, default: 200,  min: 0, max: 254}  # estimate
  torque_enable:         {addr: 40, size: 1, access: RW, area: ram,    default: 0,    min: 0, max: 1}
  goal_position:         {addr: 42, size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 1023}
  goal_time:             {addr: 44, size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 65535}
  goal_velocity:         {addr: 46, size: 2, access: RW, area: ram,    default: 0,    min: 0, max: 1023}
  lock:                  {addr: 48, size: 1, access: RW, area: ram,    default: 1,    min: 0, max: 1}
  present_position:      {addr: 56, size: 2, access: R,  area: ram,    default: 0}
  present_velocity:      {addr: 58, size: 2, access: R,  area: ram,    default: 0,    sign: magnitude15}
  present_load:          {addr: 60, size: 2, access: R,  area: ram,    default: 0,    sign: magnitude10}
  present_voltage:       {addr: 62, size: 1, access: R,  area: ram,    default: 60}
  present_temperature:   {addr: 63, size: 1, access: R,  area: ram,    default: 25}
  status:                {addr: 65, size: 1, access: R,  area: ram,    default: 0}
  moving:                {addr: 66, size: 1, access: R,  area: ram,    default: 0}
table_size: 67          # ends at Moving (66): no Present Current (the SCS series senses no current)
