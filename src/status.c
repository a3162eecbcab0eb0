/* Status codes to text. */
#include "sonarmap.h"

const char *sm_strerror(int status)
{
    switch (status) {
    case SM_OK:               return "ok";
    case SM_ERR_NULL:         return "a required pointer is NULL";
    case SM_ERR_NOT_INIT:     return "grid or mapper not initialised";
    case SM_ERR_ARG:          return "argument out of range";
    case SM_ERR_BUFFER:       return "buffer too small";
    case SM_ERR_GRID:         return "impossible grid geometry (size, a resolution outside 1 mm .. 100 m, or a corner beyond 2^18 cells)";
    case SM_ERR_SENSOR_COUNT: return "wrong sensor count or sensor index";
    case SM_ERR_CONE_ANGLE:   return "cone angle must be in (0, pi]";
    case SM_ERR_Z_RANGE:      return "sensor range needs 0 <= z_min < z_max <= 100 m";
    case SM_ERR_CONE_TOO_BIG: return "cone may exceed SM_MAX_CONE_CELLS at this resolution";
    case SM_ERR_P_HIT:        return "sensor model needs p_max in (0, 1], sigma_phi >= 1e-6 rad, falloff >= 0, "
                                     "p_miss in [0, 1), p_random >= 0, p_miss + p_random < 1";
    case SM_ERR_PARAM:        return "invalid mapper parameter";
    case SM_ERR_POSE:         return "pose is not finite or beyond 2^18 cells of the origin";
    case SM_ERR_READING:      return "range reading is NaN or negative";
    case SM_ERR_METHOD:       return "unknown mapping method";
    case SM_ERR_FRAME_SHORT:  return "frame truncated";
    case SM_ERR_FRAME_SYNC:   return "no frame sync marker";
    case SM_ERR_FRAME_VERSION:return "unsupported frame version";
    case SM_ERR_FRAME_LENGTH: return "impossible frame length";
    case SM_ERR_FRAME_CRC:    return "frame CRC mismatch";
    default:                  return "unknown status";
    }
}
