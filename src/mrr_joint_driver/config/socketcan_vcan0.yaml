# Overrides for every joint driver: SocketCAN on vcan0 (or a real can0 at 1 Mbit/s).
# Load after arm_modules.yaml:  --params-file arm_modules.yaml --params-file socketcan_vcan0.yaml
# Check a configuration against the emulator first:
#   ros2 run mrr_sim module_sim --interface socketcan --channel vcan0 --arm
/**:
  ros__parameters:
    can:
      interface: socketcan
      channel: vcan0
      bitrate: 1000000
      extra_args: "{}"
