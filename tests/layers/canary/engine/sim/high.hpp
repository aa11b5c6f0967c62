// Layer-check canary: the engine-layer header the core canary wrongly includes.
#pragma once
