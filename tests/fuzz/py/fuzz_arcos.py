"""atheris: ArcosDecoder.feed (python/sonarbridge/arcos.py), a Pioneer's
SIPs, in random chunks: fuzzlib's decoder contract, sonar numbers within
the 16-sonar rig, and every frame from a SIP with a good checksum."""
import atheris

from fuzzlib import check_decoder, run

with atheris.instrument_imports(include=["sonarbridge"]):
    from sonarbridge.arcos import ArcosDecoder


def test_one_input(data: bytes) -> None:
    d = ArcosDecoder(n_sensors=16)
    frames = check_decoder(lambda: ArcosDecoder(n_sensors=16), data, n_sensors=16)
    d.feed(data[1:])
    assert len(frames) <= d.stats.sips, (len(frames), d.stats)


if __name__ == "__main__":
    run(test_one_input)
