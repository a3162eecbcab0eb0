"""atheris: MavlinkDecoder.feed (python/sonarbridge/mavlink.py), frame
assembly from v1/v2 messages (DISTANCE_SENSOR ids 0..3 and
OBSTACLE_DISTANCE sectors 0..3 as an 8-sensor rig), in random chunks:
fuzzlib's decoder contract, sensors in the rig, and no more frames than
range readings."""
import atheris

from fuzzlib import check_decoder, run

with atheris.instrument_imports(include=["sonarbridge"]):
    from sonarbridge.mavlink import MavlinkDecoder, SensorKey

KEYS = [SensorKey(id=k) for k in range(4)] + [SensorKey(sector=k) for k in range(4)]


def make() -> MavlinkDecoder:
    return MavlinkDecoder(keys=list(KEYS), window_ms=50.0, pose_max_age_ms=0.0)


def test_one_input(data: bytes) -> None:
    d = make()
    frames = check_decoder(make, data, n_sensors=len(KEYS))
    d.feed(data[1:])
    assert len(frames) <= d.stats.range_readings, (len(frames), d.stats)


if __name__ == "__main__":
    run(test_one_input)
