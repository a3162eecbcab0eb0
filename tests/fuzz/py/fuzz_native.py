"""atheris: NativeDecoder.feed (python/sonarbridge/protocol.py) in random
chunks. Beyond fuzzlib's decoder contract: every byte is accounted for
(discarded, in a frame, or held for the next feed) and each frame
re-encodes to bytes that were in the stream."""
import atheris

from fuzzlib import check_decoder, chunked, run

with atheris.instrument_imports(include=["sonarbridge"]):
    from sonarbridge import protocol as proto


def test_one_input(data: bytes) -> None:
    frames = check_decoder(proto.NativeDecoder, data)
    stream, _ = chunked(data)
    d = proto.NativeDecoder()
    d.feed(stream)
    wire = [proto.encode(f) for f in frames]
    assert d.stats.bytes_discarded + sum(map(len, wire)) + len(d._buf) == len(stream)
    pos = 0
    for w in wire:     # in order, each whole in the stream
        pos = stream.find(w, pos)
        assert pos >= 0, w
        pos += len(w)


if __name__ == "__main__":
    run(test_one_input)
