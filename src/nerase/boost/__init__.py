"""NeRF This! boosting (the second seed system): accumulation ratios, camera walking to new views
(:mod:`nerase.boost.walk`), low-accumulation masks (:mod:`nerase.boost.masks`). Pure functions on
arrays; the field enters only as a render callable."""
