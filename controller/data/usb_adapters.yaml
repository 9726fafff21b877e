# USB-serial adapters that servo buses hang on, by USB vendor id (and product id where a vendor makes
# other things too). `--port auto` (controller/bus/autodetect.py) pings only these ports.
# Sources: the USB ID repository (usb-ids.gowdy.us / linux-usb.org usb.ids) for the names; which
# adapters servo buses use: ROBOTIS U2D2 (FTDI FT232H), the CH340/CH343/CH9102 and CP2102 boards
# sold for Feetech servos, and the vendor ids orca-core 0.12.0 lists for Dynamixel and Feetech
# adapters and ORCA's controller board (its constants.KNOWN_VIDS).
adapters:
  - {vid: 0x0403, name: FTDI}                       # FT232R, FT232H (U2D2), FT2232, FT-X
  - {vid: 0x1A86, name: QinHeng CH34x}              # CH340, CH341, CH343, CH9102
  - {vid: 0x10C4, name: Silicon Labs CP210x}
  - {vid: 0x16D0, name: MCS Electronics}            # some ROBOTIS boards (orca-core lists it)
  - {vid: 0x2F5D, name: ORCA controller board}
