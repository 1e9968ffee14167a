"""An input that reads as zero while nothing is connected to it."""

import sys

import numpy as np
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem


@TemplateSystem.define("ZeroIfUnconnected_", scope=sys.modules[__name__])
def ZeroIfUnconnected_(T):
    class Impl(LeafSystem_[T]):
        """Passes its input through, or zeros when the input has no value.

        .. pydrake_system::

            name: ZeroIfUnconnected
            input_ports:
            - (input_port_name)
            output_ports:
            - value

        A C++ system's input (the compiled quadrotor's ``external_force``) has
        no default; placed in front of one, this gives an exported input the
        Python Quadrotor's behaviour: unconnected and unfixed, it is zero.
        """

        def _construct(self, size: int = 3, input_port_name: str = "u", converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._size = int(size)
            self._input_port_name = input_port_name
            self._input = self.DeclareVectorInputPort(input_port_name, self._size)
            self.DeclareVectorOutputPort("value", self._size, self._calc_value)

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                size=other._size,
                input_port_name=other._input_port_name,
                converter=converter,
            )

        def _calc_value(self, context, output):
            if self._input.HasValue(context):
                output.SetFromVector(self._input.Eval(context))
            else:
                output.SetFromVector(np.zeros(self._size))

    return Impl


ZeroIfUnconnected = ZeroIfUnconnected_[None]
