"""What the commands do beyond training: evaluating folders, sweeps, the generalisation
experiment, the catalogue, videos, benchmarks and the cart-pole demo."""
