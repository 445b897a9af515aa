"""Human motion capture import (BVH, MVNX), retargeting to the HOAP-2 and the paper preprocessing; publishes /human_reference."""
