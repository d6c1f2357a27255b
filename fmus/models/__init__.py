"""The models floor: the pure physics of the quarter car with its air bellow (``plant``), the proportional
valve with saturation and dead zone (``valve``) and the road profiles (``road``). The controller
(``controller/``) stands on the same floor. They import the numerics and nothing of FMI."""
