"""The simulator's outputs as messages: the sim signal topics of msg_configs with their decimation, the
sensor-side extensions of the parameter file (gain, offset, delay) applied to what is published, and a model
chunk turned into the CDR bytes of each topic."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..topics import TopicCatalog, TopicSpec
from .cdr import TopicEncoder

INPUT_SIGNALS = ("pressure_rodless", "pressure_rod")   # what drives a pressure-driven model


@dataclass
class OutputTopic:
    spec: TopicSpec
    keys: list[str]
    every: int              # publish every k-th model output sample
    encoder: TopicEncoder
    publisher: Any = None
    count: int = 0
    sensors: list[Any] | None = None      # per key: sensor-side extensions (output_corrections), None: neutral
    scales: list[float] | None = None     # their gains and offsets
    offsets: list[float] | None = None
    gain_offset: bool = False             # any gain or offset not neutral
    delay_ns: int = 0                     # the message's sensor delay, a stamp shift

    def messages(self, signals: dict, stamps_ns: list[int], indices: list[int]) -> list[bytes]:
        """CDR bytes of the samples of one model chunk this topic publishes: those whose output index
        (t * output rate) is a multiple of `every`, stamped at the sample's time + the sensor delay."""
        if not self.gain_offset:
            columns = [signals[k].tolist() for k in self.keys]
        else:
            from ..measure.transforms import sensor_gain_offset

            columns = [sensor_gain_offset(signals[k], e).tolist() for k, e in zip(self.keys, self.sensors)]
        encode, every, delay_ns = self.encoder.encode, self.every, self.delay_ns
        return [encode(stamps_ns[i] + delay_ns, [c[i] for c in columns])
                for i in range(len(stamps_ns)) if indices[i] % every == 0]


def chunk_stamps(t: np.ndarray, origin: float, output_rate: float) -> tuple[list[int], list[int]]:
    """(stamps [ns] on the rig's time base, output sample indices) of a chunk's model times `t`."""
    stamps = np.rint((t + origin) * 1e9).astype(np.int64).tolist()
    indices = np.rint(t * output_rate).astype(np.int64).tolist()
    return stamps, indices


def output_topics(catalog: TopicCatalog, signal_keys: Sequence[str]) -> tuple[float, list[OutputTopic]]:
    """(model output rate, the sim signal topics with their decimation), from the msg_configs rates."""
    topics = [t for t in catalog.topics("sim") if t.signals and t.rate_hz > 0]
    if not topics:
        raise ConfigError(catalog.source, "sim", "no sim signal topic with a rate")
    rate = max(t.rate_hz for t in topics)
    out = []
    for spec in topics:
        every = rate / spec.rate_hz
        if abs(every - round(every)) > 1e-9:
            raise ConfigError(catalog.source, f"topics[{spec.key}].rate_hz.sim",
                              f"{spec.rate_hz:g} Hz does not divide the highest sim rate {rate:g} Hz")
        keys = [k for k in spec.signals if k in signal_keys]
        missing = [k for k in spec.signals if k not in signal_keys]
        if missing:
            raise ConfigError(catalog.source, f"topics[{spec.key}].signals",
                              f"the model has no output {', '.join(missing)}")
        out.append(OutputTopic(spec, keys, int(round(every)), TopicEncoder(spec, keys)))
    return rate, out


def input_corrections(params) -> dict[str, Any]:
    """Sensor-side extensions of the parameter file on the driving pressures (signal -> MeasurementEffect)."""
    from ..measure.transforms import sensor_effects

    return {k: v for k, v in sensor_effects(params).items() if k in INPUT_SIGNALS}


def output_corrections(params) -> dict[str, Any]:
    """Sensor-side extensions of the parameter file on every model output (signal -> MeasurementEffect):
    published sim signals read as the rig's sensors would record them (refine.measurement.measured_view)."""
    from ..measure.transforms import sensor_effects

    return sensor_effects(params)


def apply_output_corrections(outputs: Sequence[OutputTopic], corrections: dict[str, Any], log) -> None:
    """Per output topic: gain and offset per signal; a sensor delay shifts the stamps of the whole message,
    which is one sensor's reading (encoder angle and rate, laser position and velocity)."""
    from ..rig.sensors import NEUTRAL

    for out in outputs:
        out.sensors = [corrections.get(k, NEUTRAL) for k in out.keys]
        out.scales = [e.scale for e in out.sensors]
        out.offsets = [e.offset for e in out.sensors]
        out.gain_offset = any(g != 1.0 for g in out.scales) or any(out.offsets)
        delays = {corrections[k].delay for k in out.keys if k in corrections and corrections[k].delay != 0.0}
        if len(delays) > 1:
            log.warning(f"{out.spec.name}: different sensor delays on one message ({sorted(delays)}); "
                        f"using {max(delays):g} s")
        out.delay_ns = int(round(max(delays) * 1e9)) if delays else 0
