# A rig: a real BCU on can0. Bring the interface up first:
# sudo ip link set can0 up type can bitrate 500000
vehicle: yeo2002_10kw
clock: realtime
bus:
  interface: socketcan
  channel: can0
  bitrate: 500000
  options: {}
bcu:
  mode: external
  algorithm: I          # I: regen limited to the demanded front braking; II: not limited
  blending: closed      # closed: front lowered by the regen the motor applied; open: by the request (paper)
  timeout_cycles: 5     # input frames missing for 5 cycle times put a node in fail-safe
  reply_timeout_s: 2.0  # lockstep: a BCU that does not answer a cycle in 2 s fails the run
  startup_timeout_s: 30.0
plant_rate_hz: 1000        # plant step 1 ms; the CAN cycle is the DBC's (BENCH_Sensor, 10 ms)
plant: compiled            # or reference: the pure-Python modules, the same to the bit (docs/model.md)
rig:                       # emulated rig hardware (docs/model.md#emulated-rig)
  sensor_range_max_bar: 250.0
  sensor_adc_bits: 12
  sensor_lag_s: 0.002
  sensor_noise_bar: 0.05
  sensor_seed: 1
  pump_on_below_bar: 100.0
  pump_off_above_bar: 120.0
realtime:                  # used by clock: realtime; each is skipped with a warning where not permitted
  sched_fifo_priority: null   # e.g. 80 on a tuned rig
  cpu: null                   # e.g. 1: bench and a spawned BCU on one CPU round-trip fastest
  mlockall: false
  gc_freeze: true
  spin_s: 0.0002
  max_catchup_steps: 20
record:
  decimation: 10           # signals.csv at 100 Hz
  can_log: blf             # blf or log (candump); both read by can.LogReader
  queue_size: 100000
